# Source this file (bash): `source sim-harness/mujoco-env.sh`. It makes the MuJoCo library
# available to `cargo build -p sim-harness --features mujoco` and to the binaries it builds:
#
# 1. reads the MuJoCo version that the binding crate wraps from Cargo.lock
#    (mujoco-rs "7.0.0+mj-3.17.0": the crate's version pins MuJoCo's, so this is the one place);
# 2. installs the PyPI wheel `mujoco==<that version>` with pip if it is missing (the wheel
#    ships libmujoco.so.<version>; nothing is downloaded by the crate's build script);
# 3. makes target/mujoco-link/libmujoco.so, a symlink to the wheel's library, and exports
#    MUJOCO_DYNAMIC_LINK_DIR (the crate links dynamically against it) and LD_LIBRARY_PATH
#    (the loader finds libmujoco.so.<version> at run time).
_mj_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_mj_version="$(grep -A1 '^name = "mujoco-rs"$' "$_mj_root/Cargo.lock" | sed -n 's/^version = ".*+mj-\(.*\)"$/\1/p')"
if [ -z "$_mj_version" ]; then
    echo "mujoco-env.sh: no mujoco-rs in $_mj_root/Cargo.lock" >&2
    return 1
fi
_mj_python="${PYTHON:-python3}"
_mj_dir="$("$_mj_python" -c 'import mujoco, os; print(mujoco.__version__, os.path.dirname(mujoco.__file__))' 2>/dev/null)"
if [ "${_mj_dir%% *}" != "$_mj_version" ]; then
    "$_mj_python" -m pip install --quiet "mujoco==$_mj_version" || return 1
    _mj_dir="$("$_mj_python" -c 'import mujoco, os; print(mujoco.__version__, os.path.dirname(mujoco.__file__))')"
fi
_mj_dir="${_mj_dir#* }"
if [ ! -f "$_mj_dir/libmujoco.so.$_mj_version" ]; then
    echo "mujoco-env.sh: $_mj_dir has no libmujoco.so.$_mj_version" >&2
    return 1
fi
mkdir -p "$_mj_root/target/mujoco-link"
ln -sf "$_mj_dir/libmujoco.so.$_mj_version" "$_mj_root/target/mujoco-link/libmujoco.so"
export MUJOCO_DYNAMIC_LINK_DIR="$_mj_root/target/mujoco-link"
export LD_LIBRARY_PATH="$_mj_dir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
echo "MuJoCo $_mj_version from $_mj_dir (MUJOCO_DYNAMIC_LINK_DIR=$MUJOCO_DYNAMIC_LINK_DIR)" >&2
unset _mj_root _mj_version _mj_python _mj_dir
