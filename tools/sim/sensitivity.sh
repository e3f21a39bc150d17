#!/usr/bin/env bash
# Sensitivity of simulated grasp success to the simulator's settings (docs/SIM.md): the planner's
# 10 best grasps on N procedural objects (not the YCB test objects), executed under the default
# settings and under one changed setting at a time. Prints a markdown table.
#   tools/sim/sensitivity.sh [N objects, default 12] [work dir, default out/sim-sensitivity]
set -euo pipefail
n=${1:-12}
dir=${2:-out/sim-sensitivity}
bin=${SHAPEGRASP:-target/release/shapegrasp}
mkdir -p "$dir"
"$bin" -q objects --n "$n" --seed 77 --out "$dir/objects"
for m in "$dir"/objects/*.ply; do
  b=$(basename "$m" .ply)
  [ -f "$dir/$b.grasps.json" ] || "$bin" -q plan --mesh "$m" --n 10 --seed 1 --out "$dir/$b.grasps.json"
done
run() { # label, flags...
  local label=$1; shift
  local ok=0 all=0 top=0 objs=0
  for m in "$dir"/objects/*.ply; do
    b=$(basename "$m" .ply)
    "$bin" -q sim --mesh "$m" --grasps "$dir/$b.grasps.json" --out "$dir/$b.sim.json" "$@" > /dev/null
    read -r s t f < <(python3 -c "import json,sys; r=json.load(open('$dir/$b.sim.json')); s=r['summary']; g=r['grasps']; print(s['success'], s['trials'], int(bool(g) and g[0]['outcome']=='success'))")
    ok=$((ok + s)); all=$((all + t)); top=$((top + f)); objs=$((objs + 1))
  done
  python3 -c "print(f'| $label | {100*$top/$objs:.0f} % | {100*$ok/max($all,1):.1f} % |')"
}
echo "| setting | top-1 success ($n objects) | all planner grasps ($((n * 10)) at most) |"
echo "|---|---|---|"
run "defaults (friction 0.6, squeeze 0.3 rad, 500 kg/m^3, dt 1/240 s, 32 iterations)"
run "friction 0.3" --sim-friction 0.3
run "friction 1.0" --sim-friction 1.0
run "squeeze 0.1 rad" --sim-squeeze 0.1
run "squeeze 0.6 rad" --sim-squeeze 0.6
run "mass x2 (1000 kg/m^3)" --sim-density 1000
run "every object 0.5 kg" --sim-density 100000
run "dt 1/480 s" --sim-dt 0.0020833
run "dt 1/120 s" --sim-dt 0.0083333
run "contacts 100 Hz" --sim-contact-frequency 100
run "stiffness 10 N m/rad" --sim-stiffness 10
run "16 solver iterations" --sim-iterations 16
run "finger links 1000 kg/m^3" --sim-hand-density 1000
run "stiffness 40 N m/rad" --sim-stiffness 40
run "with disturbance" --disturb
