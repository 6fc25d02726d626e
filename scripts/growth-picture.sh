#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The lattice-growth picture for the docs: reconstructs TAKE with overlays (skincap reconstruct
# --overlay) and puts the left view of 3 frames side by side, each cropped to the tracked corners of
# the 3 frames and topped by that frame's legend (frame number, state counts, corners joined),
# scaled to at most 1600 px wide.
#   scripts/growth-picture.sh TAKE OUT.png [FRAME]
# Frames: the 3 where the most corners joined the lattice (then the most came back to state 0), in
# time order; with FRAME, FRAME-1, FRAME and FRAME+1. Needs netpbm (scripts/install-deps.sh) and a
# built skincap (SKINCAP=path, default build/host/tools/skincap).
set -euo pipefail
if [ $# -lt 2 ] || [ $# -gt 3 ]; then echo "usage: $0 TAKE OUT.png [FRAME]" >&2; exit 2; fi
take=$1 out=$2 frame=${3:-}
root=$(cd "$(dirname "$0")/.." && pwd)
skincap=${SKINCAP:-$root/build/host/tools/skincap}
[ -x "$skincap" ] || { echo "$0: no $skincap (ninja -C build/host skincap, or SKINCAP=...)" >&2; exit 1; }
for t in pngtopam pamcut pamcat pnmpad pamscale pamtopng; do
  command -v $t >/dev/null || { echo "$0: $t missing (Debian package netpbm)" >&2; exit 1; }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$skincap" reconstruct --take "$take" --out "$work/mesh" --overlay "$work/ov" >"$work/log" 2>&1 ||
  { cat "$work/log" >&2; exit 1; }
csv=$work/ov/overlays.csv
# frame,vertices,joined,back_to_0,state0..3,left_x,left_y,left_w,left_h,right_...,legend_x..h
echo "frame joined back_to_0 (frames with growth):"
awk -F, 'NR > 1 && ($3 > 0 || $4 > 0) { printf "  %s %s %s\n", $1, $3, $4 }' "$csv"
last=$(awk -F, 'END { print $1 }' "$csv")
if [ -n "$frame" ]; then
  if [ "$frame" -lt 0 ] || [ "$frame" -gt "$last" ]; then echo "$0: FRAME not in 0..$last" >&2; exit 2; fi
  first=$((frame > 0 ? frame - 1 : 0))
  [ $((first + 2)) -le "$last" ] || first=$((last >= 2 ? last - 2 : 0))
  frames=$(seq "$first" $((first + 2 > last ? last : first + 2)))
else
  frames=$(awk -F, 'NR > 1 { print $3, $4, $1 }' "$csv" | sort -k1,1nr -k2,2nr -k3,3n | head -n 3 |
           awk '{ print $3 }' | sort -n)
fi
frames=$(printf '%s\n' "$frames" | paste -sd ' ')
# One crop for all: the union of the frames' left-view corner boxes, 60 px around, in the image.
read -r x0 y0 x1 y1 lw lh < <(awk -F, -v list=" $frames " '
  NR > 1 && index(list, " " $1 " ") {
    if (!n++ || $9 < x0) x0 = $9; if (n == 1 || $10 < y0) y0 = $10
    if (n == 1 || $9 + $11 > x1) x1 = $9 + $11; if (n == 1 || $10 + $12 > y1) y1 = $10 + $12
    lw = $19 + $21 + 1; lh = $20 + $22 + 1
  }
  END { print x0 - 60, y0 - 60, x1 + 60, y1 + 60, lw, lh }' "$csv")
read -r iw ih < <(pngtopam "$work/ov/left_000000.png" | pamfile -machine | awk '{ print $4, $5 }')
x0=$((x0 < 0 ? 0 : x0)) y0=$((y0 < 0 ? 0 : y0))
x1=$((x1 > iw ? iw : x1)) y1=$((y1 > ih ? ih : y1))
panels=()
for f in $frames; do
  png=$(printf '%s/ov/left_%06d.png' "$work" "$f")
  pngtopam "$png" | pamcut -left 0 -top 0 -width "$lw" -height "$lh" >"$work/legend_$f.pam"
  pngtopam "$png" | pamcut -left "$x0" -top "$y0" -right $((x1 - 1)) -bottom $((y1 - 1)) >"$work/arm_$f.pam"
  pamcat -topbottom -jleft -black "$work/legend_$f.pam" "$work/arm_$f.pam" |
    pnmpad -black -right 12 >"$work/panel_$f.pam"
  panels+=("$work/panel_$f.pam")
done
pamcat -leftright -jtop -black "${panels[@]}" >"$work/all.pam"
w=$(pamfile -machine "$work/all.pam" | awk '{ print $4 }')
if [ "$w" -gt 1600 ]; then pamscale -width 1600 "$work/all.pam"; else cat "$work/all.pam"; fi |
  pamtopng >"$out"
echo "$out: left view, frames $frames"
