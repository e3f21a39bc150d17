#!/usr/bin/env bash
# Trains the completion network's `paper` configuration (16.9M parameters, the published
# architecture) on a GPU for a fixed number of minutes, resumably, and reports steps/s.
#
#   tools/gpu/train-paper.sh DATA OUT MINUTES [flags of `train completion`...]
#   DEVICE=cpu tools/gpu/train-paper.sh DATA OUT-cpu 5     # the same on the CPU, to compare
#
# DATA: a dataset made by `shapegrasp data make` (docs/DATASET.md), or several separated by ':'
#   (trained on as one, `train completion --data A --data B`). OUT gets everything:
#   OUT/run/      the run directory (config.json, model.bpk, metrics.jsonl, checkpoint/)
#   OUT/train.log the training log (appended on every call)
#   OUT/speed.txt epochs, steps and steps/s of this call
# Run it again with the same OUT to continue from the last checkpoint (`--resume`): epochs are
# short (STEPS_PER_EPOCH, default 100 steps) so that a stop at the time limit loses at most one.
# Builds `shapegrasp` with the `wgpu` feature (burn's wgpu backend: Vulkan, Metal or DX12) into
# target/ (the first build compiles burn again with the backend: ~20 minutes on 2 cores).
set -euo pipefail
if [ $# -lt 3 ]; then
    sed -n 2,16p "$0"
    exit 2
fi
data=$1
out=$2
minutes=$3
shift 3
device=${DEVICE:-wgpu}
steps_per_epoch=${STEPS_PER_EPOCH:-100}
case "$minutes" in
    '' | *[!0-9]*) echo "error: MINUTES must be a whole number, got '$minutes'" >&2; exit 2 ;;
esac
data_flags=()
IFS=: read -r -a roots <<< "$data"
for root in "${roots[@]}"; do
    [ -d "$root" ] || { echo "error: $root: no such dataset folder" >&2; exit 2; }
    data_flags+=(--data "$root")
done
repo=$(cd "$(dirname "$0")/../.." && pwd)
# --workspace: the features the workspace's tests build with (a -p build would resolve others
# and compile burn once more); on the CPU the build of `cargo test --workspace --release` is
# reused as it is, for the GPU burn is compiled again with the backend.
if [ "$device" = wgpu ]; then
    (cd "$repo" && cargo build --release --workspace --bins --features shapegrasp-cli/wgpu)
else
    (cd "$repo" && cargo build --release --workspace --all-targets)
fi
bin="$repo/target/release/shapegrasp"
mkdir -p "$out"
log="$out/train.log"
resume=()
if [ -f "$out/run/checkpoint/latest.json" ]; then
    resume=(--resume)
fi
epochs_before=0
[ -f "$out/run/metrics.jsonl" ] && epochs_before=$(wc -l < "$out/run/metrics.jsonl")
echo "== $(date -u +%FT%TZ) device $device, $minutes min, ${resume[*]:-new run}" >> "$log"
start=$(date +%s)
set +e
timeout --signal=INT "$((minutes * 60))" "$bin" train completion "${data_flags[@]}" --config paper \
    --variant kinect --out "$out/run" --device "$device" --steps-per-epoch "$steps_per_epoch" \
    "${resume[@]}" "$@" >> "$log" 2>&1
rc=$?
set -e
secs=$(( $(date +%s) - start ))
epochs_after=0
[ -f "$out/run/metrics.jsonl" ] && epochs_after=$(wc -l < "$out/run/metrics.jsonl")
epochs=$((epochs_after - epochs_before))
steps=$((epochs * steps_per_epoch))
# rc 124: stopped at the time limit (expected); anything else but 0 is a failure.
if [ "$rc" -ne 0 ] && [ "$rc" -ne 124 ]; then
    echo "error: training exited with status $rc; see $log" >&2
    tail -5 "$log" >&2
    exit "$rc"
fi
speed=$(awk -v s="$steps" -v t="$secs" 'BEGIN { printf "%.3f", (t > 0 ? s / t : 0) }')
echo "device $device: $epochs epochs of $steps_per_epoch steps checkpointed in $secs s: $speed steps/s (build and data loading included)" | tee "$out/speed.txt"
