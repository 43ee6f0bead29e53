#!/usr/bin/env bash
# The scaling figures of evolve/README.md, section MPI: evaluations/s of short walking
# episodes with the local backend and with 1 to 4 MPI ranks, and the round-trip cost of
# the MPI path on sphere jobs (whose evaluation costs nothing). Each figure is the best
# of $REPEAT runs, so that other load on the machine counts as little as possible.
#
#   cargo build --release -p evolve --features mpi
#   evolve/tests/mpi_scaling.sh [path/to/evolve]     (default: target/release/evolve)
#
# Not part of the test suite: it takes a few minutes and its figures depend on the machine.
set -euo pipefail
bin=${1:-${CARGO_TARGET_DIR:-target}/release/evolve}
bin=$(realpath "$bin")
REPEAT=${REPEAT:-3}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_rmaps_base_oversubscribe=1 PRTE_MCA_rmaps_default_mapping_policy=:oversubscribe
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

cat > walk.toml <<'EOF'
[run]
seed = 1
generations = 3
[search]
problem = "walk"
population = 16
[fitness]
seeds_per_genome = 2
episode_start_s = 4.0
episode_end_s = 4.0
[validate]
enabled = false
EOF
cat > sphere.toml <<'EOF'
[run]
seed = 1
generations = 40
[search]
problem = "sphere"
population = 64
[fitness]
seeds_per_genome = 4
[validate]
enabled = false
EOF

# Wall seconds and evaluations of the run in runs/$1 (from its checkpoint).
figures() {
    python3 -c 'import json,sys; c=json.load(open(sys.argv[1]+"/checkpoint.json")); print(c["history"][-1]["wall_s"], c["evaluations"])' "runs/$1"
}

n=0
# measure LABEL CONFIG COMMAND...: best of $REPEAT; prints label, evaluations/s, µs/evaluation.
measure() {
    local label=$1 cfg=$2 best=
    shift 2
    for _ in $(seq "$REPEAT"); do
        n=$((n + 1))
        timeout 600 "$@" --quiet --config "$cfg" --name "r$n" >/dev/null
        read -r wall evals < <(figures "r$n")
        if [ -z "$best" ] || python3 -c "import sys; sys.exit(not $wall < $best)"; then
            best=$wall
        fi
    done
    python3 -c "print(f'| $label | {$evals / $best:.0f} | {1e6 * $best / $evals:.1f} |')"
}

mpi() {
    local np=$1
    shift
    echo mpirun -np "$np" --bind-to none "$bin" --backend mpi "$@"
}

echo "nproc: $(nproc); load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "walk, 96 episodes of 4 s (16 genomes x 2 seeds x 3 generations)"
echo "| backend | evaluations/s | wall µs/evaluation |"
echo "|---|---|---|"
measure "local, 1 thread" walk.toml "$bin" --threads 1
measure "local, 2 threads" walk.toml "$bin" --threads 2
for spec in "1 2" "2 2" "3 1" "4 1" "4 2"; do
    read -r np t <<<"$spec"
    # shellcheck disable=SC2046
    measure "mpirun -np $np, --threads $t" walk.toml $(mpi "$np" --threads "$t")
done
echo
echo "sphere, 10240 evaluations (64 genomes x 4 seeds x 40 generations)"
echo "| backend | evaluations/s | wall µs/evaluation |"
echo "|---|---|---|"
measure "local, 1 thread" sphere.toml "$bin" --threads 1
for spec in "2 1" "2 16" "2 256" "3 1" "3 16"; do
    read -r np b <<<"$spec"
    # shellcheck disable=SC2046
    measure "mpirun -np $np, --mpi-batch $b" sphere.toml $(mpi "$np" --threads 1 --mpi-batch "$b")
done
