# shellcheck shell=bash
# What scripts/reproduce_slurm.sh and scripts/reproduce_parallel.sh share: finding the binary,
# the pre-flight, the seed lists, the rule that skips a finished seed and the run of one seed.
# Sourced, not run. Uses OUT, LPT, SCENARIO, METHODS, FIG5_TASK from the environment.

lpt_die() {
    echo "error: $*" >&2
    exit 1
}

# An absolute form of a path (need not exist; not normalised).
lpt_abs() {
    if [[ $1 == /* ]]; then printf '%s\n' "$1"; else printf '%s\n' "$PWD/$1"; fi
}

# Sets LPT to an absolute path. Unset: CHECKOUT/target/release/lpt, else `lpt` on PATH. A bare
# name (no slash): looked up on PATH. A relative path: the current directory, else CHECKOUT.
# Whether the result is an executable is the pre-flight's business.
lpt_resolve_lpt() {
    local checkout=$1 found
    if [[ -z ${LPT:-} ]]; then
        if [[ -x $checkout/target/release/lpt ]]; then
            LPT=$checkout/target/release/lpt
        else
            found=$(command -v lpt || true)
            LPT=${found:-$checkout/target/release/lpt}
        fi
    elif [[ $LPT != */* ]]; then
        found=$(command -v -- "$LPT" || true)
        LPT=${found:-$PWD/$LPT}
    elif [[ $LPT != /* ]]; then
        if [[ -e $LPT ]]; then LPT=$PWD/$LPT; else LPT=$checkout/$LPT; fi
    fi
    export LPT
}

# The pre-flight: the binary is an executable file, `lpt scenario check SCENARIO` passes and
# FIG5_TASK is a whole number. Exits with a message otherwise. A SCENARIO that names an existing
# file becomes absolute (jobs may start elsewhere).
lpt_preflight() {
    [[ -f $LPT && -x $LPT ]] ||
        lpt_die "LPT=$LPT: no executable file there (build it with \`cargo build --release\` or set LPT)"
    local check
    check=$("$LPT" scenario check "$SCENARIO" 2>&1) ||
        lpt_die "\`$LPT scenario check $SCENARIO\` failed, nothing started:"$'\n'"$check"
    if [[ -f $SCENARIO ]]; then SCENARIO=$(lpt_abs "$SCENARIO"); fi
    [[ $FIG5_TASK =~ ^[0-9]+$ ]] || lpt_die "FIG5_TASK=$FIG5_TASK: not a whole number"
    export SCENARIO
}

# The seeds of a Slurm-style list, one per line: comma-separated items N, A-B or A-B:STEP (a
# `%LIMIT` suffix is the caller's). Exits with a message on anything else.
lpt_expand_seeds() {
    local item a b step s
    local -a items
    IFS=, read -r -a items <<< "$1"
    [[ ${#items[@]} -gt 0 ]] || lpt_die "seeds '$1': empty"
    for item in "${items[@]}"; do
        if [[ $item =~ ^([0-9]+)$ ]]; then
            printf '%d\n' "$((10#$item))"
        elif [[ $item =~ ^([0-9]+)-([0-9]+)(:([0-9]+))?$ ]]; then
            a=$((10#${BASH_REMATCH[1]})) b=$((10#${BASH_REMATCH[2]})) step=$((10#${BASH_REMATCH[4]:-1}))
            [[ $a -le $b && $step -ge 1 ]] || lpt_die "seeds '$1': '$item' is not a range A-B[:STEP] with A <= B"
            for ((s = a; s <= b; s += step)); do printf '%d\n' "$s"; done
        else
            lpt_die "seeds '$1': '$item' is not N, A-B or A-B:STEP"
        fi
    done
}

# Seeds (arguments, ascending) as a compact Slurm array list: 1 2 3 5 -> 1-3,5.
lpt_compress_seeds() {
    local out="" start="" prev="" s
    for s in "$@"; do
        if [[ -n $prev && $s -eq $((prev + 1)) ]]; then
            prev=$s
            continue
        fi
        [[ -n $start ]] && out+="${out:+,}$start$([[ $prev != "$start" ]] && echo "-$prev")"
        start=$s prev=$s
    done
    [[ -n $start ]] && out+="${out:+,}$start$([[ $prev != "$start" ]] && echo "-$prev")"
    printf '%s\n' "$out"
}

# Whether OUT/seed_N is finished: its results.json is a non-empty file that parses as JSON with
# seed N, tasks T > 0, the five per-task lists (b, B, bwt, forgetting, closed_loop) of length T for
# every method of METHODS (default: its own methods_list, which must not be empty) and both
# baselines (pp, mpc); checked with python3, or where there is none, only that the file is
# non-empty and looks whole (starts with `{`, ends with `}`, holds `"seed": N`). `lpt experiment`
# writes results.json last and atomically, so a folder without one is an interrupted run. Not
# checked here: the scenario hash (`--merge` refuses, naming the folder, a seed of another one).
lpt_seed_done() {
    local seed=$1 f=$OUT/seed_$1/results.json
    [[ -f $f && -s $f ]] || return 1
    if command -v python3 > /dev/null 2>&1; then
        python3 - "$f" "$seed" "${METHODS:-}" << 'EOF'
import json, sys
path, seed, methods = sys.argv[1], int(sys.argv[2]), sys.argv[3]
try:
    with open(path) as f:
        d = json.load(f)
    t = d["tasks"]
    names = methods.split(",") if methods else d["methods_list"]
    ok = d["seed"] == seed and isinstance(t, int) and t > 0 and len(names) > 0
    for n in names:
        m = d["methods"][n]
        ok = ok and all(isinstance(m[k], list) and len(m[k]) == t for k in ("b", "B", "bwt", "forgetting", "closed_loop"))
    ok = ok and all(b in d["baselines"] for b in ("pp", "mpc"))
except Exception:
    ok = False
sys.exit(0 if ok else 1)
EOF
    else
        lpt_json_looks_whole "$f" "$seed"
    fi
}

# The check without python3: FILE starts with `{`, ends with `}` (blanks aside), holds "seed": N.
lpt_json_looks_whole() {
    local text
    text=$(< "$1") || return 1
    text=${text#"${text%%[![:space:]]*}"}
    text=${text%"${text##*[![:space:]]}"}
    [[ $text == \{* && $text == *\} ]] || return 1
    [[ $text =~ \"seed\":[[:space:]]*$2[[:space:]]*[,\}] ]]
}

# One seed: nothing when finished (lpt_seed_done), else OUT/seed_N is removed (an interrupted or
# damaged run) and `lpt experiment` writes it again. Its output goes to the caller's stdout/stderr.
lpt_run_seed() {
    local seed=$1 dir=$OUT/seed_$1
    if lpt_seed_done "$seed"; then
        echo "seed $seed: $dir/results.json is complete, skipped" >&2
        return 0
    fi
    if [[ -e $dir ]]; then
        echo "seed $seed: $dir holds no complete results.json, removed and recomputed" >&2
        rm -rf -- "$dir"
    fi
    local args=(experiment --scenario "$SCENARIO" --seed "$seed" --trace-task "$FIG5_TASK" --out "$dir" --quiet)
    [[ -n ${METHODS:-} ]] && args+=(--methods "$METHODS")
    "$LPT" "${args[@]}"
}
