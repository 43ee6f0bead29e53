#!/usr/bin/env bash
# Every check, as CI runs it. Works on a fresh machine of this project's kind: it installs
# the Rust targets and the Debian packages it needs, then runs fmt, clippy, the tests
# (including the QEMU firmware test), the docs and the no_std cross builds.
#
#   ./check.sh          everything
#   ./check.sh --quick  skip the no_std cross builds and docs (a faster local loop)
set -euo pipefail
cd "$(dirname "$0")"
quick=0
[ "${1:-}" = "--quick" ] && quick=1

# Each step is stamped with the seconds since the start, so a slow step shows in the log.
step() { printf '\n==> [%4ds] %s\n' "$SECONDS" "$*"; }

step "set-up: Rust targets and Debian packages"
# The check's target directory reaches a few GB; say how much room there is, so a full
# disk shows as such at the top of the log rather than as a linker error later.
df -h . | tail -n 1 | awk '{ print "disk: " $4 " free of " $2 }'
# rust-toolchain.toml names the targets; add them explicitly too, since some rustup
# versions only install a toolchain file's targets when the toolchain itself is missing.
rustup target add thumbv6m-none-eabi thumbv7m-none-eabi thumbv7em-none-eabihf >/dev/null
rustup component add rustfmt clippy >/dev/null
if ! command -v qemu-system-arm >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends qemu-system-arm >/dev/null
fi
qemu-system-arm --version | head -n 1

# Firmware crates are their own workspaces (Cortex-M only).
firmware=(firmware/qemu-trace firmware/walker firmware/walker-stm32f103)

# The MPI backend of evolve (feature `mpi`) needs an MPI library, and bindgen needs libclang.
mpi_pkgs=(libopenmpi-dev openmpi-bin libclang-dev pkg-config)
if ! dpkg -s "${mpi_pkgs[@]}" >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${mpi_pkgs[@]}" >/dev/null
fi
# OpenMPI refuses to run as root without these; CI runs as root on 2 cores.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1

# The viewer's browser test (sim-harness/tests/view_browser.rs): headless Chromium, with
# WebGL through its bundled SwiftShader, and a font for the page's text. Under CI the test
# fails without chromium rather than skipping.
browser_pkgs=(chromium fonts-dejavu-core)
if ! dpkg -s "${browser_pkgs[@]}" >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${browser_pkgs[@]}" >/dev/null
fi
chromium --version 2>/dev/null | head -n 1

step "cargo fmt --check"
cargo fmt --all --check
for fw in "${firmware[@]}"; do
    cargo fmt --manifest-path "$fw/Cargo.toml" --check
done

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo clippy -p controller --all-targets --features micromath --locked -- -D warnings
# mpi-test-faults = mpi + the fault injection its tests/mpi.rs needs (test only).
cargo clippy -p evolve --features mpi-test-faults --all-targets --locked -- -D warnings
for fw in "${firmware[@]}"; do
    (cd "$fw" && cargo clippy --release --locked -- -D warnings)
done
(cd firmware/walker && cargo clippy --release --locked --features corrupt-genome -- -D warnings)

step "firmware cross builds (thumbv7m-none-eabi: QEMU lm3s6965evb and STM32F103)"
for fw in "${firmware[@]}"; do
    (cd "$fw" && cargo build --release --locked)
done

step "cargo test --workspace (includes the QEMU firmware test)"
cargo test --workspace --locked
# The firmware library's host tests (the MPU-6050 driver against a fake I2C bus).
(cd firmware/walker && cargo test --lib --no-default-features --target x86_64-unknown-linux-gnu --locked)
cargo test -p controller --features micromath --locked

step "evolve over MPI: 1, 3 and 4 ranks against the local backend, worker faults"
cargo test -p evolve --features mpi-test-faults --locked --lib --test mpi

# The second physics engine (issue 24): sim-harness's feature `mujoco` links the MuJoCo
# library of the PyPI wheel `mujoco` (mujoco-env.sh pip-installs the version Cargo.lock's
# mujoco-rs wraps, and exports MUJOCO_DYNAMIC_LINK_DIR and LD_LIBRARY_PATH). The default
# build and tests above need none of it.
step "MuJoCo engine: clippy and the rapier-vs-MuJoCo tests (sim-harness and evolve --features mujoco)"
# shellcheck source=sim-harness/mujoco-env.sh
source sim-harness/mujoco-env.sh
cargo clippy -p sim-harness -p evolve --features sim-harness/mujoco,evolve/mujoco --all-targets --locked -- -D warnings
cargo test -p sim-harness --features mujoco --locked --lib --test mujoco
# A search in MuJoCo, judged in rapier (evolve's `[fitness] engine = "mujoco"`).
cargo test -p evolve --features mujoco --locked --test mujoco

if [ "$quick" = 0 ]; then
    step "no_std builds, per package, no default features"
    for target in thumbv6m-none-eabi thumbv7em-none-eabihf; do
        cargo build -p controller --no-default-features --target "$target" --locked
        cargo build -p controller --no-default-features --features micromath --target "$target" --locked
        cargo build -p servo-bus --no-default-features --target "$target" --locked
        # The supervisor: the start-up, gait and safe-stop sequence the firmware runs.
        cargo build -p supervisor --no-default-features --target "$target" --locked
    done

    step "fuzz target builds (servo-bus/fuzz, its own workspace; running it needs nightly, see servo-bus/README.md)"
    (cd servo-bus/fuzz && cargo check)

    step "cargo doc -D warnings"
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
fi

step "all checks passed"
