#!/usr/bin/env bash
# Re-run the validated learner choices on the current plant, never on the test section: the
# arithmetic, A-GEM's memory batch and the evaluated memory's rules, each by the rule it was
# first chosen with (docs/results.md, "Choosing settings by validation"), on selection seeds.
#
# Every variant is scenarios/paper.toml with the learner settings that held before the
# re-validation (BASE: memory_batch = 64, memory_eval = "label-deviation", f32, coverage,
# shuffled), the variant's changes, and the four validation drives of
# scripts/validation_drives.toml (training sections only). Then the pairs the rules read are
# compared with `lpt compare` (OUT/compare_A_B.md and .json). The S1 numbers in these folders
# are not looked at to choose.
#
#   scripts/revalidate.sh OUT [SEEDS]        (default seeds: 101,...,110)
#   ONLY=NAME scripts/revalidate.sh OUT      (one variant)
set -euo pipefail
out=${1:?usage: revalidate.sh OUT [SEEDS]}
seeds=${2:-101,102,103,104,105,106,107,108,109,110}
lpt=${LPT:-target/release/lpt}
here=$(cd "$(dirname "$0")/.." && pwd)

base='memory_batch = 64
memory_eval = "label-deviation"'

# name | methods | learner lines over BASE (";" separates lines)
variants=(
  "base|naive,agem,agem-me|"
  "f64|naive,agem,agem-me|precision = \"f64\""
  "m32|agem,agem-me|memory_batch = 32"
  "m16|agem,agem-me|memory_batch = 16"
  "L|agem-me|memory_full = \"highest-eval\";memory_offer = \"stream\";memory_eval = \"steering-effort\""
  "C1|agem-me|memory_full = \"balanced\";memory_eval = \"steering-effort\""
  "C2|agem-me|memory_eval = \"steering-effort\""
  "C3|agem-me|memory_full = \"balanced\""
  "C2m32|agem,agem-me|memory_eval = \"steering-effort\";memory_batch = 32"
)

# `key = value` lines: later lines of the same key win.
merge() {
  printf '%s\n' "$@" | awk -F' = ' 'NF { v[$1] = $0; if (!($1 in seen)) { seen[$1] = 1; k[++n] = $1 } }
    END { for (i = 1; i <= n; i++) print v[k[i]] }'
}

mkdir -p "$out"
for entry in "${variants[@]}"; do
  IFS='|' read -r name methods lines <<<"$entry"
  if [ -n "${ONLY:-}" ] && [ "$ONLY" != "$name" ]; then continue; fi
  settings=$(merge "$base" "${lines//;/$'\n'}")
  keys=$(printf '%s\n' "$settings" | awk -F' = ' '{ printf "%s%s", sep, $1; sep = "|" }')
  toml="$out/$name.toml"
  # [learner] is the last table of paper.toml: the settings go right after it, the validation
  # drives (an array of tables) after them.
  sed -e "s/^name = \"paper\"/name = \"revalidate-$name\"/" -E -e "/^($keys) = /d" \
    "$here/scenarios/paper.toml" >"$toml"
  printf '%s\n' "$settings" >>"$toml"
  cat "$here/scripts/validation_drives.toml" >>"$toml"
  "$lpt" scenario check "$toml" >/dev/null
  if [ -f "$out/$name/summary.json" ]; then continue; fi
  echo "revalidate: $name ($methods) on seeds $seeds" >&2
  "$lpt" reproduce --scenario "$toml" --seed-list "$seeds" --methods "$methods" --out "$out/$name" --quiet
done

# The pairs each rule reads: A is the incumbent.
for pair in base:f64 base:m32 base:m16 L:C1 L:C2 L:C3 L:base C2:C2m32; do
  a=${pair%%:*} b=${pair##*:}
  if [ -f "$out/$a/summary.json" ] && [ -f "$out/$b/summary.json" ]; then
    "$lpt" compare "$out/$a" "$out/$b" --out "$out/compare_${a}_$b.json" >"$out/compare_${a}_$b.md"
  fi
done
