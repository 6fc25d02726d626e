#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Compares two scripts/accuracy.sh output folders byte for byte, to show that a refactor changed no
# behaviour: each scenario's take (images, ground truth, metadata) and its reconstruction (PLY frames,
# rest model, sequence); report.csv without its timing columns (10-14, *_ns). Exit 1 on any difference.
#   scripts/compare-accuracy-outputs.sh REF_OUT NEW_OUT
# e.g. a reference from another commit:
#   git worktree add /tmp/ref REF && (cd /tmp/ref && SKINCAP_ACCURACY_OUT=/tmp/a scripts/accuracy.sh)
#   SKINCAP_ACCURACY_OUT=/tmp/b scripts/accuracy.sh && scripts/compare-accuracy-outputs.sh /tmp/a /tmp/b
set -uo pipefail
[ $# -eq 2 ] || { sed -n 3,9p "$0"; exit 2; }
ref=$1 out=$2 status=0
for s in rest bulge fast flexion occlusion seam; do
  [ -d "$ref/$s-mesh" ] || [ -d "$out/$s-mesh" ] || continue  # in neither (seam: older outputs)
  [ -d "$ref/$s-mesh" ] && [ -d "$out/$s-mesh" ] || { echo "$s: missing in $ref or $out"; status=1; continue; }
  t=$(diff -rq "$ref/$s-take" "$out/$s-take" >/dev/null && echo same)
  m=$(diff -rq --exclude=report.csv "$ref/$s-mesh" "$out/$s-mesh" >/dev/null && echo same)
  r=$(diff <(cut -d, -f1-9 "$ref/$s-mesh/report.csv") <(cut -d, -f1-9 "$out/$s-mesh/report.csv") >/dev/null && echo same)
  n=$(ls "$out/$s-mesh" | grep -c '\.ply$'); ni=$(find "$out/$s-take" -type f | wc -l)
  echo "$s: take ($ni files) ${t:-DIFFERS}, mesh ($n PLY + rest_model.yml + sequence.yml) ${m:-DIFFERS}, report.csv columns 1-9 ${r:-DIFFER}"
  [ "$t$m$r" = samesamesame ] || status=1
done
exit $status
