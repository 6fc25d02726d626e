#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The accuracy table of Core I and II: for each scenario, a simulated take (1456x1088, arm ~1 m away, 20 mm
# squares, seed 3), reconstructed with the box's core code and scored against the simulator's
# ground truth (state-0 RMSE and max error, coverage, identity errors, states 1 and 2, the
# re-acquisition delay, learned mu/sigma next to the true square). Prints a Markdown table; the takes stay in the output folder for a look.
#   scripts/accuracy.sh [FRAMES]        (default 240 frames: 4 s at 60 Hz)
#   scripts/accuracy.sh --stress [SEEDS] [FRAMES] [FIRST]
#                                       (default 24 seeds, 1..SEEDS, of 120 frames; FIRST: the
#                                       seeds FIRST..FIRST+SEEDS-1 instead): the stress
#                                       scenario, every scene parameter drawn from the seed; one row
#                                       per seed, a worst / mean row, then the targets missed.
#                                       Progress on stderr.
#   SKINCAP_ACCURACY_OUT  folder (default out/accuracy-<date>-<time>, out/accuracy-stress-... with --stress)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--stress" ]; then
  exec scripts/accuracy-stress.sh "${@:2}"
fi
frames=${1:-240}
out=${SKINCAP_ACCURACY_OUT:-out/accuracy-$(date +%Y%m%d-%H%M%S)}
skincap=build/host/tools/skincap
[ -x "$skincap" ] || { cmake --preset host >/dev/null && cmake --build --preset host --target skincap; }
mkdir -p "$out"
echo "| scenario | frames | state-0 RMSE [mm] | max [mm] | coverage | identity errors | state 1: n, RMSE [mm] | state 2: n, RMSE [mm] | re-acquired, mean delay [frames] | rest mu / sigma [mm] | true square [mm] | reported ≤60°: mean / worst | 60–70° | 70–75° | join delay [frames] | state-0 RMSE ≤60° / 60–70° / 70–75° [mm] |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for s in rest bulge fast flexion occlusion seam; do
  $skincap sim --scenario "$s" --frames "$frames" --seed 3 --out "$out/$s-take" >/dev/null
  $skincap reconstruct --take "$out/$s-take" --out "$out/$s-mesh" >"$out/$s-reconstruct.log" 2>&1
  $skincap score --take "$out/$s-take" --recon "$out/$s-mesh" >"$out/$s-score.txt" 2>/dev/null
  python3 - "$s" "$frames" "$out/$s-score.txt" "$out/$s-mesh/rest_model.yml" "$out/$s-take/fabric.yml" <<'PY'
import re, sys
s, frames, score, rest, fabric = sys.argv[1:]
t = open(score).read()
def state(k, name):
    return re.search(rf"^{k} {name}\s+(\d+)\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)", t, re.M)
row = state(0, "two views")
s1 = state(1, "one view")
s2 = state(2, "interpolated")
rq = re.search(r"^re-acquisition: (\d+) corners back in state 0, mean delay ([0-9.]+)", t, re.M)
cov = re.search(r"^coverage: ([0-9.]+)", t, re.M)
ide = re.search(r"^identity errors: (\d+)", t, re.M)
r = open(rest).read()
mu = float(re.search(r"mu_mm:\s*([-0-9.e+]+)", r).group(1))
sg = float(re.search(r"sigma_mm:\s*([-0-9.e+]+)", r).group(1))
sq = re.search(r"square_mm:\s*([-0-9.e+]+)", open(fabric).read())
def band(b):
    return re.search(rf"^angle {re.escape(b)}: visible (\d+) reported ([0-9.]+) worst ([0-9.]+) rmse_mm ([0-9.]+)", t, re.M)
b60, b70, b75 = band("<=60"), band("60-70"), band("70-75")
jd = re.search(r"^join delay: corners (\d+) mean ([0-9.]+)", t, re.M)
print(f"| {s} | {frames} | {float(row.group(2)):.4f} | {float(row.group(4)):.3f} | {cov.group(1)} | "
      f"{ide.group(1)} | {s1.group(1)}, {float(s1.group(2)):.3f} | {s2.group(1)}, {float(s2.group(2)):.3f} | "
      f"{rq.group(1)}, {float(rq.group(2)):.2f} | {mu:.3f} / {sg:.3f} | {float(sq.group(1)):g} | "
      f"{100 * float(b60.group(2)):.2f} / {100 * float(b60.group(3)):.2f} % | {100 * float(b70.group(2)):.2f} % | "
      f"{100 * float(b75.group(2)):.2f} % | {float(jd.group(2)):.2f} | "
      f"{float(b60.group(4)):.4f} / {float(b70.group(4)):.4f} / {float(b75.group(4)):.4f} |")
PY
done
