#!/usr/bin/env bash
# `lpt reproduce` with GNU parallel: one `lpt experiment --seed N --out OUT/seed_N` per seed,
# JOBS at a time, then `lpt reproduce --merge OUT --out OUT` (summary.json, summary.md, figures).
#
#   scripts/reproduce_parallel.sh OUT [SEEDS] [JOBS]
#
# SEEDS: a count (1..=N, default 10) or a comma-separated list (items N or A-B); JOBS:
# experiments at once (default: the number of cores). Environment: LPT (the binary; default
# target/release/lpt, else lpt on PATH), SCENARIO (default paper), METHODS (comma-separated;
# default the scenario's), FIG5_TASK (default 39), RAYON_NUM_THREADS (threads per experiment,
# default 1). It checks first (the binary runs, `lpt scenario check SCENARIO` passes) and starts
# nothing if a check fails. A seed whose OUT/seed_N/results.json is complete is skipped (the rule:
# lpt_seed_done in scripts/reproduce_lib.sh), any other seed folder is removed and recomputed;
# `--merge` then checks every folder (and fails, naming it, if one is from another scenario).
# Logs: OUT/logs/seed_N.log per seed, OUT/logs/parallel.joblog.
set -euo pipefail

out=${1:?usage: $0 OUT [SEEDS] [JOBS]}
seeds=${2:-10}
jobs=${3:-$(nproc)}
here=$(cd "$(dirname "$0")/.." && pwd)
# shellcheck source=scripts/reproduce_lib.sh
source "$here/scripts/reproduce_lib.sh"
OUT=$(lpt_abs "$out")
export OUT SCENARIO=${SCENARIO:-paper} METHODS=${METHODS:-} FIG5_TASK=${FIG5_TASK:-39}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
command -v parallel > /dev/null || lpt_die "GNU parallel is not installed"
[[ $jobs =~ ^[1-9][0-9]*$ ]] || lpt_die "JOBS=$jobs: not a whole number >= 1"
lpt_resolve_lpt "$here"
lpt_preflight
if [[ $seeds =~ ^[0-9]+$ ]]; then
    [[ $seeds -ge 1 ]] || lpt_die "SEEDS=$seeds: at least 1"
    all=$(seq 1 "$seeds")
else
    all=$(lpt_expand_seeds "$seeds") || exit 1
fi
todo=()
while read -r seed; do
    if lpt_seed_done "$seed"; then
        echo "seed $seed: $OUT/seed_$seed/results.json is complete, skipped" >&2
    else
        todo+=("$seed")
    fi
done <<< "$all"

# One seed into OUT/seed_N, its output in OUT/logs/seed_N.log (shown when it fails).
run_seed() {
    local log=$OUT/logs/seed_$1.log
    lpt_run_seed "$1" > "$log" 2>&1 || { cat "$log" >&2; return 1; }
    echo "seed $1: done" >&2
}
export -f run_seed lpt_run_seed lpt_seed_done lpt_json_looks_whole

mkdir -p "$OUT/logs"
if [[ ${#todo[@]} -gt 0 ]]; then
    printf '%s\n' "${todo[@]}" |
        parallel --jobs "$jobs" --halt now,fail=1 --joblog "$OUT/logs/parallel.joblog" run_seed {}
else
    echo "every seed is complete: merging only" >&2
fi
"$LPT" reproduce --merge "$OUT" --scenario "$SCENARIO" --fig5-task "$FIG5_TASK" --out "$OUT"
