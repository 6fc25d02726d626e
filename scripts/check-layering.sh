#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Dependencies run one way (docs/architecture.md). CMake links give each target what it may link;
# all of core's rooms share one include root, so this checks what links cannot: which room's
# headers each folder includes, and the system headers core must not touch (sockets, threads,
# clocks, devices).
#   scripts/check-layering.sh [TREE]     (default: this checkout; tests run it on a broken copy)
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"
fail=0
check() {  # check <folder> <regex of forbidden includes> <why>
  [ -e "$1" ] || return 0
  local hits
  hits=$(grep -rnE "^\s*#\s*include\s*[<\"]($2)" "$1" --include='*.cpp' --include='*.hpp' --include='*.h' || true)
  if [ -n "$hits" ]; then
    echo "layering: $1 must not include $3:"; echo "$hits"; fail=1
  fi
}
rooms() {  # the core rooms other than those named: rooms "base|track" -> "capture|io|anim|sim"
  local all="base track capture io anim sim" out=() r
  for r in $all; do [[ "|$1|" == *"|$r|"* ]] || out+=("$r"); done
  local IFS='|'; echo "${out[*]}"
}
core_room() {  # core_room <room> <rooms it may include, '|'-separated>
  local forbidden="skincap/core/($(rooms "$1|$2"))/"
  check "core/include/skincap/core/$1" "$forbidden" "core/$(rooms "$1|$2" | sed 's/|/, core\//g')"
  check "core/src/$1" "$forbidden" "core/$(rooms "$1|$2" | sed 's/|/, core\//g')"
}

# core: the standard library, Eigen and OpenCV only.
os='thread|future|mutex|condition_variable|chrono|ctime|time\.h|sys/|netinet/|arpa/|unistd\.h|poll\.h'
libs='boost/|asio|libcamera/|gpiod|systemd/|spdlog/|CLI/|yaml-cpp/|sodium|nlohmann/'
check core "$os|$libs|skincap/(hal|net|firmware|tools)/" "OS, threads, clocks, sockets, devices or upper layers"
# core's rooms: track (the paper) and capture use only base; io uses base and track's types;
# anim and sim use base and io.
core_room base ""
core_room track "base"
core_room capture "base"
core_room io "base|track"
core_room anim "base|io"
core_room sim "base|io"

check hal 'skincap/(net|firmware|tools)/' "net, firmware or tools"
check hal 'skincap/core/(track|anim)/' "core/track or core/anim (hal moves frames, it does not track them)"
# net: wire is pure (core's base, no crypto, no JSON); udp and control build on it.
check net 'skincap/(hal|firmware|tools)/|libcamera/|gpiod' "hal, firmware, tools or devices"
check net 'skincap/core/(track|capture|io|anim|sim)/' "core beyond base (the mesh model, results)"
check net/wire 'sodium|nlohmann/|boost/|asio|skincap/net/(udp|control)/' "crypto, JSON, Asio or the transports"
check net/udp 'sodium|nlohmann/|skincap/net/control/' "the control channel"
check net/control 'skincap/net/udp/' "the mesh stream's transport"
# Inside hal: the contract (include/skincap/hal/*.hpp) includes neither backend/ nor a backend;
# only the device backends touch device libraries, and no backend includes another.
hits=$(grep -nE '^\s*#\s*include\s*[<"](skincap/hal/[a-z_]+/|libcamera/|gpiod)' hal/include/skincap/hal/*.hpp 2>/dev/null || true)
if [ -n "$hits" ]; then
  echo "layering: hal's contract must not include backend/, a backend or a device library:"; echo "$hits"; fail=1
fi
check hal/sim    'skincap/hal/(replay|panel|libcamera|gpiod|device)/|libcamera/|gpiod' "another backend or a device library"
check hal/replay 'skincap/hal/(sim|panel|libcamera|gpiod|device)/|libcamera/|gpiod' "another backend or a device library"
check hal/panel  'skincap/hal/(sim|replay|libcamera|gpiod|device)/|libcamera/|gpiod' "another backend or a device library"
# firmware: the daemon runs on a hal::Board and knows neither the sim world nor a device. Only its
# board factory (firmware/board/) chooses and makes the board.
fw_forbidden='skincap/core/(sim|anim)/|skincap/hal/(sim|device|libcamera|gpiod|replay)/|libcamera/|gpiod'
check firmware/src "$fw_forbidden" "the sim world, animation export or a device backend (firmware/board/ chooses the board)"
check firmware/include "$fw_forbidden" "the sim world, animation export or a device backend (firmware/board/ chooses the board)"
check firmware/skincapd.cpp "$fw_forbidden" "the sim world, animation export or a device backend (firmware/board/ chooses the board)"
[ "$fail" = 0 ] && echo "layering: ok"
exit "$fail"
