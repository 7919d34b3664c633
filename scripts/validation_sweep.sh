#!/usr/bin/env bash
# Choose the excitation of the experience by validation, never on the test section.
#
# For every candidate setting below, write a scenario = scenarios/paper-strict.toml plus the
# setting's [tasks.excitation] plus four closed-loop validation drives on the TRAINING sections
# at speeds and profiles that are not in the stream, and run `lpt experiment` for each
# selection seed. Summaries: `lpt reproduce --merge OUT/SETTING --out OUT/SETTING` (its
# "validation" rows). The S1 numbers in these folders are not looked at to choose.
#
#   scripts/validation_sweep.sh OUT [SEEDS...]       (default seeds: 101 102 103)
set -euo pipefail
out=${1:?usage: validation_sweep.sh OUT [SEEDS...]}
shift
seeds=${*:-101 102 103}
lpt=${LPT:-target/release/lpt}
here=$(cd "$(dirname "$0")/.." && pwd)

validation=$(cat "$here/scripts/validation_drives.toml")

# name | initial_offset | [tasks.excitation] body
settings=(
  "strict|0.3|"
  "offset1|1.0|"
  "kicks|0.3|initial_heading = 0.05
kick_interval = 4.0
kick_lateral = 0.5
kick_heading = 0.05"
  "noise|0.3|noise_std = 0.03
noise_bandwidth = 1.0"
  "kicks_strong|0.3|initial_heading = 0.1
kick_interval = 3.0
kick_lateral = 1.0
kick_heading = 0.1"
  "combined|1.0|initial_heading = 0.05
kick_interval = 4.0
kick_lateral = 0.5
kick_heading = 0.05
noise_std = 0.02
noise_bandwidth = 1.0"
)

mkdir -p "$out"
for entry in "${settings[@]}"; do
  IFS='|' read -r name offset body <<<"$entry"
  dir="$out/$name"
  mkdir -p "$dir"
  toml="$dir/scenario.toml"
  sed -e "s/^name = \"paper-strict\"/name = \"sweep-$name\"/" \
      -e "s/^initial_offset = 0.3/initial_offset = $offset/" "$here/scenarios/paper-strict.toml" >"$toml"
  printf '%s\n' "$validation" >>"$toml"
  if [ -n "$body" ]; then printf '\n[tasks.excitation]\n%s\n' "$body" >>"$toml"; fi
  "$lpt" scenario check "$toml" >/dev/null
  for seed in $seeds; do
    if [ -f "$dir/seed_$seed/results.json" ]; then continue; fi
    echo "sweep: $name seed $seed" >&2
    "$lpt" experiment --scenario "$toml" --seed "$seed" --out "$dir/seed_$seed" --quiet >/dev/null 2>"$dir/seed_$seed.log"
  done
done
