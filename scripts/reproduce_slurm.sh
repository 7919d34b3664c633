#!/usr/bin/env bash
# `lpt reproduce` on a Slurm cluster: a job array with one `lpt experiment` per seed (the array
# index is the seed), then a merge job that starts when every array task has succeeded.
#
#   OUT=runs/paper bash scripts/reproduce_slurm.sh     # submits the array and the merge
#   OUT=runs/paper sbatch --array=1-20 scripts/reproduce_slurm.sh   # the array alone
#
# Environment: OUT (required), LPT (the binary, default target/release/lpt of this checkout),
# SCENARIO (default paper), METHODS (default the scenario's), FIG5_TASK (default 39), ARRAY
# (seeds, default 1-10). The merge is `lpt reproduce --merge OUT --out OUT`.
#SBATCH --job-name=lpt-seed
#SBATCH --array=1-10
#SBATCH --cpus-per-task=3
#SBATCH --time=00:30:00
#SBATCH --output=slurm-lpt-%A_%a.out
set -euo pipefail

: "${OUT:?set OUT to the output folder}"
here=${SLURM_SUBMIT_DIR:-$(cd "$(dirname "$0")/.." && pwd)}
LPT=${LPT:-$here/target/release/lpt}
SCENARIO=${SCENARIO:-paper}
FIG5_TASK=${FIG5_TASK:-39}
export OUT LPT SCENARIO FIG5_TASK METHODS=${METHODS:-}

if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
    # On the login node: submit the array, then the merge with a dependency on all its tasks.
    array=$(sbatch --parsable --array="${ARRAY:-1-10}" --export=ALL "$0")
    array=${array%%;*}
    merge=$(sbatch --parsable --job-name=lpt-merge --cpus-per-task=1 --time=00:10:00 \
        --dependency=afterok:"$array" --export=ALL --output=slurm-lpt-merge-%j.out \
        --wrap "\"$LPT\" reproduce --merge \"$OUT\" --scenario \"$SCENARIO\" --fig5-task $FIG5_TASK --out \"$OUT\"")
    echo "submitted array job $array (one seed per task) and merge job $merge (after all succeed)"
    exit 0
fi

# One array task: the seed is the array index; the methods share the task's CPUs.
seed=$SLURM_ARRAY_TASK_ID
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
args=(experiment --scenario "$SCENARIO" --seed "$seed" --trace-task "$FIG5_TASK" --out "$OUT/seed_$seed" --quiet)
[[ -n $METHODS ]] && args+=(--methods "$METHODS")
exec "$LPT" "${args[@]}"
