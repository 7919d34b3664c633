#!/usr/bin/env bash
# `lpt reproduce` with GNU parallel: one `lpt experiment --seed N --out OUT/seed_N` per seed,
# JOBS at a time, then `lpt reproduce --merge OUT --out OUT` (summary.json, summary.md, figures).
#
#   scripts/reproduce_parallel.sh OUT [SEEDS] [JOBS]
#
# SEEDS: a count (1..=N, default 10) or a comma-separated list; JOBS: experiments at once
# (default: the number of cores). Environment: LPT (the binary; default target/release/lpt, else
# lpt on PATH), SCENARIO (default paper), METHODS (comma-separated; default the scenario's),
# FIG5_TASK (default 39), RAYON_NUM_THREADS (threads per experiment, default 1).
# A seed folder that already holds a results.json is skipped; `--merge` then checks it (and
# fails, naming it, if it is incomplete or from another scenario).
set -euo pipefail

out=${1:?usage: $0 OUT [SEEDS] [JOBS]}
seeds=${2:-10}
jobs=${3:-$(nproc)}
here=$(cd "$(dirname "$0")/.." && pwd)
if [[ -z ${LPT:-} ]]; then
    if [[ -x $here/target/release/lpt ]]; then LPT=$here/target/release/lpt; else LPT=lpt; fi
fi
export LPT OUT=$out SCENARIO=${SCENARIO:-paper} METHODS=${METHODS:-} FIG5_TASK=${FIG5_TASK:-39}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
command -v parallel > /dev/null || { echo "error: GNU parallel is not installed" >&2; exit 1; }

# One seed: an `lpt experiment` into OUT/seed_N (skipped when its results.json exists).
run_seed() {
    local seed=$1 dir=$OUT/seed_$1
    if [[ -f $dir/results.json ]]; then
        echo "seed $seed: $dir/results.json exists, skipped" >&2
        return 0
    fi
    local args=(experiment --scenario "$SCENARIO" --seed "$seed" --trace-task "$FIG5_TASK" --out "$dir" --quiet)
    [[ -n $METHODS ]] && args+=(--methods "$METHODS")
    "$LPT" "${args[@]}" > /dev/null 2> "$OUT/seed_$seed.log" || { cat "$OUT/seed_$seed.log" >&2; return 1; }
    echo "seed $seed: done" >&2
}
export -f run_seed

mkdir -p "$out"
if [[ $seeds == *,* ]]; then tr ',' '\n' <<< "$seeds"; else seq 1 "$seeds"; fi |
    parallel --jobs "$jobs" --halt now,fail=1 run_seed {}
"$LPT" reproduce --merge "$out" --scenario "$SCENARIO" --fig5-task "$FIG5_TASK" --out "$out"
