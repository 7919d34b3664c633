#!/usr/bin/env bash
# `lpt reproduce` on a Slurm cluster: a job array with one `lpt experiment` per seed (the array
# index is the seed), then a merge job that starts when every array task has succeeded.
#
#   OUT=runs/paper bash scripts/reproduce_slurm.sh     # checks, submits the array and the merge
#   OUT=runs/paper sbatch --array=1-20 scripts/reproduce_slurm.sh   # the array alone
#
# Environment: OUT (required), LPT (the binary, default target/release/lpt of this checkout),
# SCENARIO (default paper), METHODS (default the scenario's), FIG5_TASK (default 39), ARRAY
# (seeds, default 1-10), CPUS (CPUs of each job, default 1), TIME (time limit of each job,
# default 00:30:00). The merge is `lpt reproduce --merge OUT --out OUT`.
# Submitting checks first (the binary runs, `lpt scenario check SCENARIO` passes, a node has CPUS
# CPUs) and submits nothing if a check fails; seeds whose OUT/seed_N/results.json is complete are
# left out of the array (the rule: lpt_seed_done in scripts/reproduce_lib.sh); logs go to
# OUT/logs/. The header below is for the array alone (its log lands in the submit directory).
#SBATCH --job-name=lpt-seed
#SBATCH --array=1-10
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --output=slurm-lpt-%A_%a.out
set -euo pipefail

: "${OUT:?set OUT to the output folder}"
SCENARIO=${SCENARIO:-paper}
FIG5_TASK=${FIG5_TASK:-39}
export OUT SCENARIO FIG5_TASK METHODS=${METHODS:-}

if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
    # On the login node: check, then submit the array and the merge.
    script=$(cd "$(dirname "$0")" && pwd)/$(basename "$0")
    checkout=$(cd "$(dirname "$script")/.." && pwd)
    # shellcheck source=scripts/reproduce_lib.sh
    source "$checkout/scripts/reproduce_lib.sh"
    CPUS=${CPUS:-1}
    TIME=${TIME:-00:30:00}
    ARRAY=${ARRAY:-1-10}
    command -v sbatch > /dev/null || lpt_die "sbatch not found: this script submits to Slurm"
    [[ $CPUS =~ ^[1-9][0-9]*$ ]] || lpt_die "CPUS=$CPUS: not a whole number >= 1"
    [[ -n $TIME ]] || lpt_die "TIME is empty"
    lpt_resolve_lpt "$checkout"
    lpt_preflight
    if command -v sinfo > /dev/null; then
        # The largest node (sinfo's %c is CPUs per node, "4+" for a mix): a job asking for more
        # would pend forever without an error.
        most=$(sinfo -h -o %c 2> /dev/null | tr -dc '0-9\n' | sort -n | tail -n 1 || true)
        if [[ -n $most && $CPUS -gt $most ]]; then
            lpt_die "CPUS=$CPUS but the largest node has $most CPUs: the jobs would never start (set CPUS=$most or less)"
        fi
    fi
    limit=""
    if [[ $ARRAY == *%* ]]; then limit=%${ARRAY##*%} ARRAY=${ARRAY%%%*}; fi
    all=$(lpt_expand_seeds "$ARRAY") || exit 1
    OUT=$(lpt_abs "$OUT")
    todo=() finished=()
    while read -r seed; do
        if lpt_seed_done "$seed"; then finished+=("$seed"); else todo+=("$seed"); fi
    done <<< "$all"
    mkdir -p "$OUT/logs"
    export OUT LPT_CHECKOUT=$checkout
    if [[ ${#finished[@]} -gt 0 ]]; then
        echo "seeds $(lpt_compress_seeds "${finished[@]}"): complete results.json in $OUT, skipped"
    fi
    common=(--parsable --cpus-per-task="$CPUS" --time="$TIME" --export=ALL)
    # The merge job's shell expands these (exported with --export=ALL).
    # shellcheck disable=SC2016
    merge_cmd='export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}; exec "$LPT" reproduce --merge "$OUT" --scenario "$SCENARIO" --fig5-task "$FIG5_TASK" --out "$OUT"'
    if [[ ${#todo[@]} -eq 0 ]]; then
        merge=$(sbatch "${common[@]}" --job-name=lpt-merge \
            --output="$OUT/logs/merge-%j.out" --wrap "$merge_cmd")
        echo "every seed is complete: submitted merge job ${merge%%;*} only (log $OUT/logs/merge-${merge%%;*}.out)"
        exit 0
    fi
    spec=$(lpt_compress_seeds "${todo[@]}")$limit
    array=$(sbatch "${common[@]}" --job-name=lpt-seed --array="$spec" \
        --output="$OUT/logs/seed_%a-%A.out" "$script")
    array=${array%%;*}
    if ! merge=$(sbatch "${common[@]}" --job-name=lpt-merge \
        --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
        --output="$OUT/logs/merge-%j.out" --wrap "$merge_cmd"); then
        lpt_die "submitted array job $array (seeds $spec) but not the merge: run \`$LPT reproduce --merge $OUT --out $OUT\` once it has finished, or \`scancel $array\`"
    fi
    merge=${merge%%;*}
    echo "submitted array job $array (seeds $spec, one per task, $CPUS CPU(s), $TIME each) and merge job $merge (after all succeed; cancelled if one fails)"
    echo "logs: $OUT/logs/; cancel both with: scancel $array $merge"
    exit 0
fi

# One array task: the seed is the array index; the methods share the task's CPUs. The submit
# path exports LPT (absolute) and LPT_CHECKOUT; the array alone finds the checkout from the
# job's command (Slurm runs a copy of this script), else takes the submit directory.
checkout=${LPT_CHECKOUT:-}
if [[ -z $checkout && -n ${SLURM_JOB_ID:-} ]] && command -v scontrol > /dev/null; then
    command_path=$(scontrol show job "$SLURM_JOB_ID" 2> /dev/null | sed -n 's/^ *Command=//p' | head -n 1 || true)
    if [[ $command_path == /* && -f $(dirname "$command_path")/reproduce_lib.sh ]]; then
        checkout=$(cd "$(dirname "$command_path")/.." && pwd)
    fi
fi
checkout=${checkout:-${SLURM_SUBMIT_DIR:-$PWD}}
[[ -f $checkout/scripts/reproduce_lib.sh ]] ||
    { echo "error: $checkout/scripts/reproduce_lib.sh not found (set LPT_CHECKOUT to the lpt checkout)" >&2; exit 1; }
# shellcheck source=scripts/reproduce_lib.sh
source "$checkout/scripts/reproduce_lib.sh"
lpt_resolve_lpt "$checkout"
[[ -f $LPT && -x $LPT ]] || lpt_die "LPT=$LPT: no executable file there"
seed=$SLURM_ARRAY_TASK_ID
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
mkdir -p "$OUT"
lpt_run_seed "$seed"
