#!/usr/bin/env bash
# Choose the evaluated memory's rules by validation, never on the test section
# (the rule is benches/results/memory-rules/RULE.md, fixed before the runs).
#
# For every candidate below, write a scenario = scenarios/paper.toml plus the candidate's
# learner settings plus the four validation drives of scripts/validation_sweep.sh (training
# sections only), and run `lpt reproduce` on the selection seeds. Compare with
# `lpt compare OUT/L OUT/C1` etc.
#
#   scripts/memory_rules_sweep.sh OUT [SEEDS]        (default seeds: 101,...,110)
set -euo pipefail
out=${1:?usage: memory_rules_sweep.sh OUT [SEEDS]}
seeds=${2:-101,102,103,104,105,106,107,108,109,110}
lpt=${LPT:-target/release/lpt}
here=$(cd "$(dirname "$0")/.." && pwd)

validation=$(cat "$here/scripts/validation_drives.toml")

# name | methods | memory_full | memory_offer | memory_eval
candidates=(
  "L|naive,agem,agem-me|highest-eval|stream|steering-effort"
  "C1|agem-me|balanced|shuffled|steering-effort"
  "C2|agem-me|coverage|shuffled|steering-effort"
  "C3|agem-me|balanced|shuffled|label-deviation"
  "C4|agem-me|coverage|shuffled|label-deviation"
)

mkdir -p "$out"
for entry in "${candidates[@]}"; do
  IFS='|' read -r name methods full offer eval <<<"$entry"
  if [ -n "${ONLY:-}" ] && [ "$ONLY" != "$name" ]; then continue; fi
  toml="$out/$name.toml"
  # [learner] is the last table of paper.toml: its keys go right after it, the validation
  # drives (an array of tables) after them.
  sed -e "s/^name = \"paper\"/name = \"memory-rules-$name\"/" \
      -e '/^memory_full\|^memory_offer\|^memory_eval/d' "$here/scenarios/paper.toml" >"$toml"
  printf 'memory_full = "%s"\nmemory_offer = "%s"\nmemory_eval = "%s"\n' "$full" "$offer" "$eval" >>"$toml"
  printf '%s\n' "$validation" >>"$toml"
  "$lpt" scenario check "$toml" >/dev/null
  echo "memory rules: $name ($full, $offer, $eval) on seeds $seeds" >&2
  "$lpt" reproduce --scenario "$toml" --seed-list "$seeds" --methods "$methods" --out "$out/$name" --quiet
done
