#!/usr/bin/env bash
# Choose the policy's inputs (`learner.inputs`) by validation, never on the test section S1.
#
# For every choice of inputs, write a scenario = the built-in `adapt-load` (the paper's runs on
# the paper car, then on the loaded car) with that `learner.inputs`, plus eight closed-loop
# validation drives on the TRAINING sections (the four of scripts/validation_drives.toml, each
# with the paper car and with the loaded car, as further tests named V-...), and run
# `lpt reproduce` over the selection seeds (not the reporting seeds 1-10) for A-GEM and LL-ME.
# scripts/history_validation.py then reads the validation drives only.
#
# The rule, fixed before the runs: for each method, the late validation completion (the share
# of the eight validation drives completed after each task of the second half of the loaded
# phase), per seed. A history choice is chosen over the paper's inputs only if LL-ME's mean is
# higher and the paired exact Wilcoxon test over the seeds gives p <= 0.1; otherwise the
# paper's inputs stay. Ties between history choices: the higher mean, then the lower median
# max|e_y| of the completed validation drives.
#
#   scripts/history_validation.sh OUT [SEEDS]     (default seeds: 101,102,103,104,105)
#
# CHOICES (default "paper steer measured residual residual-only") runs a subset; the paper's
# inputs are always needed for the paired test.
set -euo pipefail
out=${1:?usage: history_validation.sh OUT [SEEDS]}
seeds=${2:-101,102,103,104,105}
lpt=${LPT:-target/release/lpt}
loaded='vehicle = { preset = "paper-load-sensitive", mass = 2600.0, yaw_inertia = 5200.0, cg_to_front = 1.6, cg_to_rear = 1.4, cg_height = 0.5 }'

drives() {
  for car in nominal loaded; do
    while read -r section speed profile; do
      printf '\n[[evaluation.tests]]\nname = "V-%s-%s-%s-%s"\nsection = "%s"\nspeed = %s\nprofile = "%s"\n' \
        "$section" "$speed" "${profile//:/}" "$car" "$section" "$speed" "$profile"
      if [ "$car" = loaded ]; then printf '%s\n' "$loaded"; fi
    done <<<"S2 11.25 sine:1:50
S3 8.25 sine:1:50
S3 12.75 ramp:-1.5
S2 5.25 constant"
  done
}

mkdir -p "$out"
for inputs in ${CHOICES:-paper steer measured residual residual-only}; do
  dir="$out/$inputs"
  mkdir -p "$dir"
  toml="$dir/scenario.toml"
  "$lpt" scenario show adapt-load |
    sed -e "s/^name = \"adapt-load\"/name = \"adapt-load-$inputs\"/" \
        -e "s/^\[learner\]$/[learner]\ninputs = \"$inputs\"/" >"$toml"
  drives >>"$toml"
  "$lpt" scenario check "$toml" >/dev/null
  echo "history validation: $inputs, seeds $seeds" >&2
  "$lpt" reproduce --scenario "$toml" --seed-list "$seeds" --methods agem,agem-me --out "$dir" --quiet \
    >"$dir/reproduce.log" 2>&1
done
