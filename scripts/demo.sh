#!/usr/bin/env bash
# README's main command: installs what is missing, builds, and runs the simulated capture of a take
# (scene -> sim trigger and cameras -> the box's pairing code -> take writer), then prints where it is.
#   SKINCAP_DEMO_OUT  folder for the results (default out/demo-<date>-<time>)
#   SKINCAP_DEMO_FRAMES  frames to capture (default 120: 2 s at 60 Hz)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake --preset host >/dev/null
cmake --build --preset host --target skincap
out=${SKINCAP_DEMO_OUT:-out/demo-$(date +%Y%m%d-%H%M%S)}
frames=${SKINCAP_DEMO_FRAMES:-120}
mkdir -p "$out"
build/host/tools/skincap sim --scenario occlusion --frames "$frames" --seed 1 --out "$out/take"
echo "demo: simulated take with ground truth in $(cd "$out" && pwd)/take"
