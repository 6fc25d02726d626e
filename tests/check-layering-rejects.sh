#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# scripts/check-layering.sh must fail on a wrong include: on a copy of the tree, each case below
# adds one include against the rules and expects the check to fail naming the file; the untouched
# copy must pass.
#   tests/check-layering-rejects.sh SOURCE_DIR WORK_DIR
set -euo pipefail
src=$1 work=$2
rm -rf "$work"; mkdir -p "$work"
copy() {
  rm -rf "$work/tree"; mkdir -p "$work/tree"
  (cd "$src" && cp -r scripts core hal net firmware tools "$work/tree/")
}
copy
"$work/tree/scripts/check-layering.sh" "$work/tree" >/dev/null || { echo "the untouched copy fails"; exit 1; }
status=0
while IFS='|' read -r file include; do
  copy
  sed -i "0,/^#include/s||#include \"$include\"\n#include|" "$work/tree/$file"
  if out=$("$work/tree/scripts/check-layering.sh" "$work/tree" 2>&1); then
    echo "FAIL: $file including $include passed the check"; status=1
  elif ! grep -q "$file" <<<"$out"; then
    echo "FAIL: $file including $include: the check failed without naming the file:"; echo "$out"; status=1
  else
    echo "ok: $file including $include rejected"
  fi
done <<'CASES'
core/src/track/tracker.cpp|skincap/core/io/take.hpp
core/src/track/xcorner.cpp|skincap/core/sim/scene.hpp
core/include/skincap/core/capture/frame_pairing.hpp|skincap/core/track/tracker.hpp
core/src/io/take.cpp|skincap/core/anim/rig.hpp
core/src/anim/rig.cpp|skincap/core/sim/scene.hpp
core/src/sim/scene.cpp|skincap/core/track/tracker.hpp
core/src/base/mesh.cpp|skincap/core/io/ply.hpp
core/src/track/tracker.cpp|thread
net/wire/src/wire_codec.cpp|sodium.h
net/wire/src/wire_codec.cpp|skincap/core/track/tracker.hpp
hal/src/clock.cpp|skincap/net/udp/udp_publisher.hpp
hal/sim/src/sim_board.cpp|skincap/hal/device/device_board.hpp
firmware/src/pipeline.cpp|skincap/hal/sim/sim_board.hpp
firmware/src/controller.cpp|skincap/core/sim/scene.hpp
firmware/include/skincap/firmware/pipeline.hpp|skincap/hal/libcamera/libcamera_camera.hpp
firmware/skincapd.cpp|skincap/core/anim/export.hpp
CASES
rm -rf "$work"
exit "$status"
