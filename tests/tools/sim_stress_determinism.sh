#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# ctest: `skincap sim --scenario stress` is deterministic: two seeds of a few frames, each rendered
# twice, give identical take folders (images, ground truth, calibration, stress.yml), and the two
# seeds differ. Cheap: no reconstruction.
#   sim_stress_determinism.sh SKINCAP_BIN WORK_DIR [FRAMES]
set -euo pipefail
bin=$1
work=$2
frames=${3:-8}
rm -rf "$work"
mkdir -p "$work"
for seed in 5 17; do
  for run in a b; do
    "$bin" sim --scenario stress --frames "$frames" --seed "$seed" --out "$work/$seed-$run" >"$work/$seed-$run.log"
  done
  [ -f "$work/$seed-a/stress.yml" ] || { echo "seed $seed: no stress.yml in the take" >&2; exit 1; }
  n=$(find "$work/$seed-a/left" -name '*.png' | wc -l)
  [ "$n" -eq "$frames" ] || { echo "seed $seed: $n left frames, expected $frames" >&2; exit 1; }
  diff -r "$work/$seed-a" "$work/$seed-b" || { echo "seed $seed: two renders differ" >&2; exit 1; }
  grep -q "stress seed $seed:" "$work/$seed-a.log" || { echo "seed $seed: no summary line" >&2; exit 1; }
done
if cmp -s "$work/5-a/stress.yml" "$work/17-a/stress.yml" || cmp -s "$work/5-a/left/000000.png" "$work/17-a/left/000000.png"; then
  echo "seeds 5 and 17 drew the same take" >&2
  exit 1
fi
echo "stress takes of seeds 5 and 17 ($frames frames) rendered twice: identical; the seeds differ"
rm -rf "$work"
