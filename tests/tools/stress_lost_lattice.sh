#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# ctest: stress seed 38's occluder (450 mm from the cameras) sweeps over most of the lattice from
# frame 28 while the arm accelerates downwards (up to 16 px a frame). The interpolated corners
# under it move with the rigid motion of the measured ones, so the corners it uncovers are found
# where they are and taken back: the lattice is never lost. Before, their estimates lagged a
# frame's motion behind, nothing was found again, and from frame 40 the whole lattice was lost
# for the rest of the take (state 3; earlier still, frame 48 brought it back two squares over:
# 412 identity-error vertex-frames). Identity errors stay 0 and state 0 as precise as anywhere.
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
grep -E '^[0-3] |identity errors|^angle <=60' "$work/score.txt"
grep -q '^identity errors: 0 vertex-frames' "$work/score.txt" || {
  echo "seed 38: identity errors under the occluder" >&2; exit 1; }
lost=$(awk '$1 == 3 && $2 == "lost" {print $3}' "$work/score.txt")
[ "${lost:-1}" -eq 0 ] || { echo "seed 38: $lost vertex-frames lost (state 3): the lattice was lost" >&2; exit 1; }
reported=$(awk '$1 == "angle" && $2 == "<=60:" {print $6}' "$work/score.txt")
awk -v r="$reported" 'BEGIN { exit !(r >= 0.97) }' || {
  echo "seed 38: corners at <= 60 deg reported $reported of the visible, under 0.97" >&2; exit 1; }
echo "stress seed 38, 56 frames: the lattice followed under the occluder (0 lost, <=60 deg reported $reported), no identity error"
rm -rf "$work"
