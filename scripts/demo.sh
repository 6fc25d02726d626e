#!/usr/bin/env bash
# README's main command: installs what is missing, builds, runs the simulated capture of a take
# (scene -> sim trigger and cameras -> the box's pairing code -> take writer), reconstructs it offline
# with the box's core code (PLY mesh frames and overlay pictures) and scores it against the
# simulator's ground truth, then prints where everything is.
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
skincap=build/host/tools/skincap
$skincap sim --scenario occlusion --frames "$frames" --seed 1 --out "$out/take"
$skincap reconstruct --take "$out/take" --out "$out/mesh" --overlay "$out/overlay"
$skincap score --take "$out/take" --recon "$out/mesh"
out_abs=$(cd "$out" && pwd)
echo "demo: take with ground truth   $out_abs/take"
echo "demo: PLY mesh frames           $out_abs/mesh"
echo "demo: tracked corners drawn     $out_abs/overlay"
