#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# ctest: stress seed 38's occluder (450 mm from the cameras) hides the whole lattice from frame 40
# while the arm moves about two squares. Corners lost that long, with no anchored neighbour, must
# not come back by their last positions: before, frame 48 brought the lattice back two squares
# over in state 0 (412 identity-error vertex-frames over 56 frames, state-0 RMSE 14.9 mm). Now it
# stays lost (state 3, said so), with no identity error and state 0 as precise as anywhere.
#   stress_lost_lattice.sh SKINCAP_BIN WORK_DIR
set -euo pipefail
bin=$1
work=$2
rm -rf "$work"
mkdir -p "$work"
"$bin" sim --scenario stress --frames 56 --seed 38 --out "$work/take" >"$work/sim.log"
"$bin" reconstruct --take "$work/take" --out "$work/mesh" >"$work/reconstruct.log"
"$bin" score --take "$work/take" --recon "$work/mesh" --max-rmse 0.1 >"$work/score.txt" || {
  echo "seed 38: score failed or state-0 RMSE over 0.1 mm:" >&2; cat "$work/score.txt" >&2; exit 1; }
grep -E '^[0-3] |identity errors' "$work/score.txt"
grep -q '^identity errors: 0 vertex-frames' "$work/score.txt" || {
  echo "seed 38: identity errors after the whole lattice was lost" >&2; exit 1; }
lost=$(awk '$1 == 3 && $2 == "lost" {print $3}' "$work/score.txt")
[ "${lost:-0}" -gt 0 ] || { echo "seed 38: no corner reported lost" >&2; exit 1; }
echo "stress seed 38, 56 frames: whole lattice lost and kept lost ($lost vertex-frames in state 3), no identity error"
rm -rf "$work"
