#!/usr/bin/env bash
# The sweep scripts (scripts/reproduce_slurm.sh, scripts/reproduce_parallel.sh) against stub
# sbatch / sinfo / scontrol / parallel (tests/sched/bin, first on PATH, recording what they are
# given) and a fake lpt (tests/sched/lpt-stub): no cargo, no scheduler, about a second.
#   bash tests/sched/run.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
unset OUT LPT SCENARIO METHODS FIG5_TASK ARRAY CPUS TIME LPT_CHECKOUT RAYON_NUM_THREADS \
    SLURM_ARRAY_TASK_ID SLURM_JOB_ID SLURM_SUBMIT_DIR SLURM_CPUS_PER_TASK \
    STUB_SBATCH_FAIL_CALL STUB_SINFO_CPUS STUB_SCONTROL_COMMAND STUB_LPT_FAIL_SEED
export PATH="$here/bin:$PATH" SCHED_REC=$T/rec
# The system's python3 ahead of a slow wrapper (pyenv's shim takes half a second a call).
if [[ -x /usr/bin/python3 ]]; then
    mkdir -p "$T/python"
    ln -s /usr/bin/python3 "$T/python/python3"
    PATH="$T/python:$PATH"
fi

# A checkout of its own: the scripts and target/release/lpt (the fake), so nothing here depends
# on a build of the real one.
CO=$T/checkout
mkdir -p "$CO/scripts" "$CO/target/release"
cp "$repo"/scripts/reproduce_slurm.sh "$repo"/scripts/reproduce_parallel.sh "$repo"/scripts/reproduce_lib.sh "$CO/scripts/"
cp "$here/lpt-stub" "$CO/target/release/lpt"
FAKE=$CO/target/release/lpt
SLURM=$CO/scripts/reproduce_slurm.sh
PAR=$CO/scripts/reproduce_parallel.sh

passed=0 failed=0
ok() {
    passed=$((passed + 1))
}
bad() {
    failed=$((failed + 1))
    echo "FAIL: $*" >&2
    echo "  last stdout: $(cat "$T/last.out" 2> /dev/null)" >&2
    echo "  last stderr: $(cat "$T/last.err" 2> /dev/null)" >&2
}
check() { # MESSAGE COMMAND...: passes when COMMAND succeeds
    local msg=$1
    shift
    if "$@"; then ok; else bad "$msg"; fi
}
fresh() { # a new record (the current directory $T/cwd stays)
    rm -rf "$SCHED_REC"
    mkdir -p "$SCHED_REC"
}
run() { # COMMAND...: runs it in $T/cwd, output in last.out/last.err, sets rc
    rc=0
    (cd "$T/cwd" && "$@") > "$T/last.out" 2> "$T/last.err" || rc=$?
}
calls() { cat "$SCHED_REC/sbatch.count" 2> /dev/null || echo 0; }
has_arg() { grep -qxF -- "$2" "$SCHED_REC/sbatch.$1.args"; }
has_env() { grep -qxF -- "$2" "$SCHED_REC/sbatch.$1.env"; }
arg_after() { # N OPTION: the argument after OPTION in call N
    grep -xF -A1 -- "$2" "$SCHED_REC/sbatch.$1.args" | sed -n 2p
}
err_has() { grep -qF -- "$1" "$T/last.err"; }
lpt_called() { grep -qF -- "$1" "$SCHED_REC/lpt.log" 2> /dev/null; }
complete_seed() { # DIR SEED: a finished seed folder, as lpt experiment leaves it
    SCHED_REC=$T/scratch "$FAKE" experiment --seed "$2" --out "$1/seed_$2" > /dev/null
}
mkdir -p "$T/scratch" "$T/cwd"

# --- Slurm: the pre-flight submits nothing when something is wrong ---------------------------
fresh
run env OUT=out LPT="$T/no-such-lpt" SCENARIO=quick bash "$SLURM"
check "slurm: missing binary exits non-zero" test "$rc" -ne 0
check "slurm: missing binary is named" err_has "$T/no-such-lpt"
check "slurm: missing binary submits nothing" test "$(calls)" -eq 0

fresh
printf '#!/bin/sh\n' > "$T/not-executable"
run env OUT=out LPT="$T/not-executable" SCENARIO=quick bash "$SLURM"
check "slurm: non-executable binary refused" test "$rc" -ne 0 -a "$(calls)" -eq 0

fresh
run env OUT=out LPT="$FAKE" SCENARIO=no-such-scenario bash "$SLURM"
check "slurm: bad scenario exits non-zero" test "$rc" -ne 0
check "slurm: bad scenario says why" err_has "no-such-scenario: no such scenario file"
check "slurm: bad scenario submits nothing" test "$(calls)" -eq 0
check "slurm: bad scenario creates no OUT" test ! -e "$T/cwd/out"

fresh
run env OUT=out LPT="$FAKE" SCENARIO=quick CPUS=3 STUB_SINFO_CPUS=2 bash "$SLURM"
check "slurm: CPUS above the largest node refused" test "$rc" -ne 0 -a "$(calls)" -eq 0
check "slurm: CPUS refusal names the node size" err_has "largest node has 2 CPUs"

fresh
run env OUT=out LPT="$FAKE" SCENARIO=quick CPUS=0 bash "$SLURM"
check "slurm: CPUS=0 refused" test "$rc" -ne 0 -a "$(calls)" -eq 0
fresh
run env OUT=out LPT="$FAKE" SCENARIO=quick ARRAY=3-1 bash "$SLURM"
check "slurm: a bad ARRAY refused" test "$rc" -ne 0 -a "$(calls)" -eq 0
fresh
run env -u OUT LPT="$FAKE" SCENARIO=quick bash "$SLURM"
check "slurm: no OUT refused" test "$rc" -ne 0 -a "$(calls)" -eq 0

# --- Slurm: the submission ---------------------------------------------------------------------
# Seeds 1-6 asked; 2 and 4 finished, 3 truncated (damaged), 5 an empty folder: 1,3,5,6 to run.
fresh
OUTA=$T/cwd/out
complete_seed "$OUTA" 2
complete_seed "$OUTA" 4
complete_seed "$OUTA" 3
head -c 40 "$OUTA/seed_3/results.json" > "$OUTA/seed_3/r" && mv "$OUTA/seed_3/r" "$OUTA/seed_3/results.json"
touch "$OUTA/seed_3/stale.csv"
mkdir -p "$OUTA/seed_5"
# LPT relative to the current directory, as typed
run env OUT=out LPT=../checkout/target/release/lpt SCENARIO=quick ARRAY=1-6 CPUS=2 TIME=01:15:00 bash "$SLURM"
check "slurm: submission succeeds" test "$rc" -eq 0
check "slurm: two jobs submitted (array, merge)" test "$(calls)" -eq 2
check "slurm: finished seeds left out of the array" has_arg 1 --array=1,3,5-6
check "slurm: array CPUS" has_arg 1 --cpus-per-task=2
check "slurm: array TIME" has_arg 1 --time=01:15:00
check "slurm: merge CPUS" has_arg 2 --cpus-per-task=2
check "slurm: merge TIME" has_arg 2 --time=01:15:00
check "slurm: array log under OUT/logs" has_arg 1 "--output=$OUTA/logs/seed_%a-%A.out"
check "slurm: merge log under OUT/logs" has_arg 2 "--output=$OUTA/logs/merge-%j.out"
check "slurm: OUT/logs created before submission" test -d "$OUTA/logs"
check "slurm: array exports everything" has_arg 1 --export=ALL
check "slurm: merge exports everything" has_arg 2 --export=ALL
check "slurm: absolute LPT exported" has_env 1 "LPT=$T/cwd/../checkout/target/release/lpt"
check "slurm: absolute OUT exported" has_env 1 "OUT=$OUTA"
check "slurm: checkout exported" has_env 1 "LPT_CHECKOUT=$CO"
check "slurm: the array runs this script" test "$(tail -n 1 "$SCHED_REC/sbatch.1.args")" = "$SLURM"
check "slurm: merge after the array succeeded" has_arg 2 --dependency=afterok:101
check "slurm: merge cancelled if the array fails" has_arg 2 --kill-on-invalid-dep=yes
check "slurm: submit message names both job ids" grep -qF "array job 101" "$T/last.out"
check "slurm: submit message names the merge id" grep -qF "scancel 101 102" "$T/last.out"
check "slurm: pre-flight ran scenario check" lpt_called "scenario check quick"
check "slurm: damaged seed still there until its task runs" test -e "$OUTA/seed_3/stale.csv"

# The merge job's command, run as Slurm's --wrap would (sh, with the exported environment).
wrap=$(arg_after 2 --wrap)
mapfile -t merge_env < "$SCHED_REC/sbatch.2.env"
run env "${merge_env[@]}" SLURM_CPUS_PER_TASK=2 sh -c "$wrap"
check "slurm: merge command succeeds" test "$rc" -eq 0
check "slurm: merge command runs lpt reproduce --merge OUT" \
    lpt_called "reproduce --merge $OUTA --scenario quick --fig5-task 39 --out $OUTA | RAYON_NUM_THREADS=2"

# A task of that array, run from a copy of the script as Slurm does, with the exported variables.
mkdir -p "$T/spool"
cp "$SLURM" "$T/spool/slurm_script"
mapfile -t array_env < "$SCHED_REC/sbatch.1.env"
task() { # SEED: one array task in $T/cwd with call 1's environment
    run env "${array_env[@]}" SLURM_ARRAY_TASK_ID="$1" SLURM_JOB_ID=77 SLURM_CPUS_PER_TASK=2 \
        SLURM_SUBMIT_DIR="$T/cwd" bash "$T/spool/slurm_script"
}
task 3
check "slurm task: damaged seed recomputed" test "$(grep -c -- "--seed 3 " "$SCHED_REC/lpt.log")" -eq 1
check "slurm task: damaged folder removed first" test ! -e "$OUTA/seed_3/stale.csv"
check "slurm task: results written" test -s "$OUTA/seed_3/results.json"
check "slurm task: methods share the task's CPUs" lpt_called "--seed 3 --trace-task 39 --out $OUTA/seed_3 --quiet | RAYON_NUM_THREADS=2"
task 2
check "slurm task: a finished seed is not recomputed" test "$(grep -c -- "--seed 2 " "$SCHED_REC/lpt.log")" -eq 0
check "slurm task: a finished seed succeeds" test "$rc" -eq 0

# Resubmitting: only what is still missing; once all are finished, the merge alone.
fresh
complete_seed "$OUTA" 1
complete_seed "$OUTA" 3
complete_seed "$OUTA" 5
run env OUT=out LPT="$FAKE" SCENARIO=quick ARRAY=1-6 bash "$SLURM"
check "slurm resubmit: only seed 6 in the array" has_arg 1 --array=6
check "slurm: CPUS default 1" has_arg 1 --cpus-per-task=1
check "slurm: TIME default 00:30:00" has_arg 1 --time=00:30:00
check "slurm: default merge CPUS/TIME" has_arg 2 --cpus-per-task=1
complete_seed "$OUTA" 6
fresh
run env OUT=out LPT="$FAKE" SCENARIO=quick ARRAY=1-6%2 bash "$SLURM"
check "slurm all finished: succeeds" test "$rc" -eq 0
check "slurm all finished: only the merge" test "$(calls)" -eq 1
check "slurm all finished: it is the merge" has_arg 1 --job-name=lpt-merge
check "slurm all finished: no dependency" bash -c "! grep -q -- --dependency '$SCHED_REC/sbatch.1.args'"
fresh
run env OUT=out LPT="$FAKE" SCENARIO=quick ARRAY=5-8%2 bash "$SLURM"
check "slurm: a %LIMIT suffix is kept" has_arg 1 --array=7-8%2

# A merge that cannot be submitted: non-zero, and the array id said.
fresh
run env OUT=out2 LPT="$FAKE" SCENARIO=quick ARRAY=1-2 STUB_SBATCH_FAIL_CALL=2 bash "$SLURM"
check "slurm: failed merge submission exits non-zero" test "$rc" -ne 0
check "slurm: failed merge submission names the array" err_has "submitted array job 101"

# A scenario file given relative becomes absolute for the jobs.
fresh
echo 'name = "mine"' > "$T/cwd/mine.toml"
run env OUT=out3 LPT="$FAKE" SCENARIO=mine.toml ARRAY=1 bash "$SLURM"
check "slurm: scenario file exported absolute" has_env 1 "SCENARIO=$T/cwd/mine.toml"

# --- Slurm: the array alone (sbatch --array=... scripts/reproduce_slurm.sh) --------------------
# Submitted from another directory, no LPT: the checkout is found from the job's command.
fresh
run env SLURM_ARRAY_TASK_ID=1 SLURM_JOB_ID=500 SLURM_SUBMIT_DIR="$T/cwd" STUB_SCONTROL_COMMAND="$SLURM" \
    OUT=alone SCENARIO=quick bash "$T/spool/slurm_script"
check "slurm alone: default LPT from the script's checkout" test "$rc" -eq 0 -a -s "$T/cwd/alone/seed_1/results.json"
fresh
run env SLURM_ARRAY_TASK_ID=2 SLURM_JOB_ID=501 SLURM_SUBMIT_DIR="$T/cwd" STUB_SCONTROL_COMMAND="$SLURM" \
    OUT=alone SCENARIO=quick LPT=target/release/lpt bash "$T/spool/slurm_script"
check "slurm alone: a relative LPT found in the checkout" test "$rc" -eq 0 -a -s "$T/cwd/alone/seed_2/results.json"
fresh
run env SLURM_ARRAY_TASK_ID=3 SLURM_JOB_ID=502 SLURM_SUBMIT_DIR="$T/cwd" STUB_SCONTROL_COMMAND="$SLURM" \
    OUT=alone SCENARIO=quick LPT="$T/no-such-lpt" bash "$T/spool/slurm_script"
check "slurm alone: a missing binary fails the task" test "$rc" -ne 0
check "slurm alone: and says so" err_has "$T/no-such-lpt"

# --- GNU parallel -------------------------------------------------------------------------------
fresh
run env LPT="$T/no-such-lpt" SCENARIO=quick bash "$PAR" pout 3 2
check "parallel: missing binary exits non-zero" test "$rc" -ne 0
check "parallel: missing binary starts nothing" test ! -e "$SCHED_REC/parallel.args"
fresh
run env LPT="$FAKE" SCENARIO=no-such-scenario bash "$PAR" pout 3 2
check "parallel: bad scenario exits non-zero" test "$rc" -ne 0
check "parallel: bad scenario says why" err_has "no such scenario file"
check "parallel: bad scenario starts nothing" test ! -e "$SCHED_REC/parallel.args"
fresh
run env LPT="$FAKE" SCENARIO=quick bash "$PAR" pout 3 0
check "parallel: JOBS=0 refused" test "$rc" -ne 0 -a ! -e "$SCHED_REC/parallel.args"

fresh
POUT=$T/cwd/pout
complete_seed "$POUT" 1
complete_seed "$POUT" 4
mkdir -p "$POUT/seed_2" && echo '{"seed": 2' > "$POUT/seed_2/results.json"
run env LPT="$FAKE" SCENARIO=quick METHODS=naive,agem bash "$PAR" pout 5 3
check "parallel: succeeds" test "$rc" -eq 0
check "parallel: --jobs JOBS" grep -qxF -A1 -- --jobs "$SCHED_REC/parallel.args"
check "parallel: JOBS=3 passed" test "$(grep -xF -A1 -- --jobs "$SCHED_REC/parallel.args" | sed -n 2p)" = 3
check "parallel: halts on the first failure" grep -qxF "now,fail=1" "$SCHED_REC/parallel.args"
check "parallel: joblog under OUT/logs" grep -qxF "$POUT/logs/parallel.joblog" "$SCHED_REC/parallel.args"
check "parallel: finished seeds not in the input" test "$(tr '\n' ' ' < "$SCHED_REC/parallel.input")" = "2 3 5 "
check "parallel: seed logs under OUT/logs" test -s "$POUT/logs/seed_3.log"
check "parallel: damaged seed recomputed" test "$(grep -c -- "--seed 2 " "$SCHED_REC/lpt.log")" -eq 1
check "parallel: finished seed not recomputed" test "$(grep -c -- "--seed 4 " "$SCHED_REC/lpt.log")" -eq 0
check "parallel: methods passed" lpt_called "--seed 5 --trace-task 39 --out $POUT/seed_5 --quiet --methods naive,agem | RAYON_NUM_THREADS=1"
check "parallel: merge at the end" lpt_called "reproduce --merge $POUT --scenario quick --fig5-task 39 --out $POUT"

fresh
run env LPT="$FAKE" SCENARIO=quick bash "$PAR" pout 1-2,4-5 2
check "parallel: all finished succeeds" test "$rc" -eq 0
check "parallel: all finished runs no parallel" test ! -e "$SCHED_REC/parallel.args"
check "parallel: all finished still merges" lpt_called "reproduce --merge $POUT"

fresh
run env LPT="$FAKE" SCENARIO=quick STUB_LPT_FAIL_SEED=7 bash "$PAR" pout 6,7 2
check "parallel: a failed seed exits non-zero" test "$rc" -ne 0
check "parallel: a failed seed shows its log" err_has "seed 7: stub failure"
check "parallel: no merge after a failure" bash -c "! grep -qF 'reproduce --merge' '$SCHED_REC/lpt.log'"

# --- The skip rule and the seed lists (scripts/reproduce_lib.sh) ---------------------------------
# shellcheck source=scripts/reproduce_lib.sh
source "$CO/scripts/reproduce_lib.sh"
check "lib: ranges and steps" test "$(lpt_expand_seeds 1-3,7,10-14:2 | tr '\n' ' ')" = "1 2 3 7 10 12 14 "
check "lib: compact lists" test "$(lpt_compress_seeds 1 2 3 5 7 8)" = "1-3,5,7-8"
check "lib: a bad list refused" bash -c "source '$CO/scripts/reproduce_lib.sh'; ! (lpt_expand_seeds 1,x > /dev/null 2>&1)"
OUT=$T/lib
complete_seed "$OUT" 1
check "lib: a complete seed is done" lpt_seed_done 1
check "lib: not for another seed number" bash -c "mkdir -p '$OUT/seed_9' && cp '$OUT/seed_1/results.json' '$OUT/seed_9/' && OUT='$OUT' && source '$CO/scripts/reproduce_lib.sh' && ! lpt_seed_done 9"
check "lib: a missing folder is not done" bash -c "OUT='$OUT'; source '$CO/scripts/reproduce_lib.sh'; ! lpt_seed_done 2"
mkdir -p "$OUT/seed_3" && : > "$OUT/seed_3/results.json"
check "lib: an empty results.json is not done" bash -c "OUT='$OUT'; source '$CO/scripts/reproduce_lib.sh'; ! lpt_seed_done 3"
check "lib: without python3, a whole file passes" lpt_json_looks_whole "$OUT/seed_1/results.json" 1
check "lib: without python3, a truncated file fails" bash -c "source '$CO/scripts/reproduce_lib.sh'; head -c 50 '$OUT/seed_1/results.json' > '$T/cut.json'; ! lpt_json_looks_whole '$T/cut.json' 1"
check "lib: without python3, another seed fails" bash -c "source '$CO/scripts/reproduce_lib.sh'; ! lpt_json_looks_whole '$OUT/seed_1/results.json' 11"
if command -v python3 > /dev/null; then
    check "lib: a method missing is not done" bash -c "OUT='$OUT' METHODS=naive,gem; source '$CO/scripts/reproduce_lib.sh'; ! lpt_seed_done 1"
    check "lib: a short list is not done" bash -c "mkdir -p '$OUT/seed_4' && sed 's/\"bwt\": \[0, 0\]/\"bwt\": [0]/' '$OUT/seed_1/results.json' | sed 's/\"seed\": 1/\"seed\": 4/' > '$OUT/seed_4/results.json' && OUT='$OUT' && source '$CO/scripts/reproduce_lib.sh' && ! lpt_seed_done 4"
fi

if command -v shellcheck > /dev/null; then
    check "shellcheck: the scripts, this test and its stubs" bash -c "cd '$repo' && shellcheck -x scripts/reproduce_slurm.sh scripts/reproduce_parallel.sh scripts/reproduce_lib.sh tests/sched/run.sh tests/sched/lpt-stub tests/sched/bin/*"
else
    echo "sched: shellcheck not installed, not run"
fi

echo "sched: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
