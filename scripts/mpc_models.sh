#!/usr/bin/env bash
# The MPC's model against a changed car, one deterministic drive each (no seed enters an MPC
# drive): the heavy car (mass +30 %, yaw inertia +30 %, CG 0.2 m further back and 0.15 m
# higher) and the wet road (friction 0.75) on scenarios/paper.toml, with the MPC planning on
# the true car, on the stale one (the paper car) and adaptively from the stale one.
#   1. the forgetting factor of the adaptive model by the four validation drives of
#      scripts/validation_drives.toml (training sections only): the lowest mean max abs(e_y)
#      over the drives and both cars wins;
#   2. S1 at 8, 10 and 12 m/s, reported, not used to choose.
#
#   scripts/mpc_models.sh OUT        (prints the two tables; the scenarios stay in OUT)
set -euo pipefail
out=${1:?usage: mpc_models.sh OUT}
lpt=${LPT:-target/release/lpt}
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"

paper="$here/scenarios/paper.toml"
heavy() {
  sed -e 's/^mass = 2000.0/mass = 2600.0/' -e 's/^yaw_inertia = 4000.0/yaw_inertia = 5200.0/' \
    -e 's/^cg_to_front = 1.4/cg_to_front = 1.6/' -e 's/^cg_to_rear = 1.6/cg_to_rear = 1.4/' \
    -e 's/^cg_height = 0.35/cg_height = 0.5/' "$paper"
}
wet() { sed -e 's/^\[road\]$/[road]\nfriction = 0.75/' "$paper"; }
# write CAR MODEL [FORGETTING]: OUT/CAR-MODEL[-FORGETTING].toml, its path on stdout
write() {
  local file="$out/$1-${2//:/_}${3:+-$3}.toml" extra=""
  [ -n "${3:-}" ] && extra="\nadaptive_forgetting = $3"
  "$1" | sed -e "s/^\[mpc\]$/[mpc]\nmodel = \"$2\"$extra/" >"$file"
  "$lpt" scenario check "$file" >/dev/null
  echo "$file"
}
# drive FILE SECTION SPEED PROFILE: "max_abs_ey" or "off" (the drive failed)
drive() {
  "$lpt" track --scenario "$1" --section "$2" --speed "$3" --profile "$4" --json |
    python3 -c 'import json, sys; d = json.load(sys.stdin); print("%.4f" % d["max_abs_ey"] if d["completed"] else "off")'
}
validation=("S2 11.25 sine:1:50" "S3 8.25 sine:1:50" "S3 12.75 ramp:-1.5" "S2 5.25 constant")
stale=paper-load-sensitive

echo "| forgetting | heavy: four validation drives, max abs(e_y) [m] | wet | mean |"
echo "|---|---|---|---|"
for lam in 0.8 0.9 0.95 0.98 0.99 0.995 0.999; do
  row="" sum=0
  for car in heavy wet; do
    f=$(write "$car" "adaptive:$stale" "$lam")
    cells=""
    for d in "${validation[@]}"; do
      read -r sec v prof <<<"$d"
      e=$(drive "$f" "$sec" "$v" "$prof")
      cells="$cells $e"
      sum=$(python3 -c "print($sum + (${e/off/2.0}))")
    done
    row="$row |$cells"
  done
  echo "| $lam$row | $(python3 -c "print('%.4f' % ($sum / 8))") |"
done

echo
echo "| car | MPC model | S1 8 m/s | 10 m/s | 12 m/s |"
echo "|---|---|---|---|---|"
for car in heavy wet; do
  for model in true "nominal:$stale" "adaptive:$stale"; do
    f=$(write "$car" "$model")
    cells=""
    for v in 8 10 12; do cells="$cells | $(drive "$f" S1 "$v" constant)"; done
    echo "| $car | $model$cells |"
  done
done
