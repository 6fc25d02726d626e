#!/usr/bin/env bash
# Dependencies run one way: core <- hal, net <- firmware, tools. CMake links give each target only the
# include paths of what it may use; this catches what links cannot: system headers that core must not
# touch (sockets, threads, clocks, devices) and includes against the direction of the layers.
set -euo pipefail
cd "$(dirname "$0")/.."
fail=0
check() {  # check <folder> <regex of forbidden includes> <why>
  local hits
  hits=$(grep -rnE "^\s*#\s*include\s*[<\"]($2)" "$1" --include='*.cpp' --include='*.hpp' --include='*.h' || true)
  if [ -n "$hits" ]; then
    echo "layering: $1 must not include $3:"; echo "$hits"; fail=1
  fi
}
core_forbidden='thread|future|mutex|condition_variable|chrono|ctime|time\.h|sys/|netinet/|arpa/|unistd\.h|poll\.h|boost/|asio|libcamera/|gpiod|systemd/|spdlog/|CLI/|yaml-cpp/|skincap/(hal|net|firmware|tools)/'
check core "$core_forbidden" "OS, threads, clocks, sockets, devices or upper layers"
check hal  'skincap/(net|firmware|tools)/' "net, firmware or tools"
check net  'skincap/(hal|firmware|tools)/|libcamera/|gpiod' "hal, firmware, tools or devices"
# Inside hal: the contract (include/skincap/hal/*.hpp) includes neither backend/ nor a backend;
# only the device backends touch device libraries, and no backend includes another.
hits=$(grep -nE '^\s*#\s*include\s*[<"](skincap/hal/[a-z_]+/|libcamera/|gpiod)' hal/include/skincap/hal/*.hpp || true)
if [ -n "$hits" ]; then
  echo "layering: hal's contract must not include backend/, a backend or a device library:"; echo "$hits"; fail=1
fi
check hal/sim    'skincap/hal/(replay|panel|libcamera|gpiod)/|libcamera/|gpiod' "another backend or a device library"
check hal/replay 'skincap/hal/(sim|panel|libcamera|gpiod)/|libcamera/|gpiod' "another backend or a device library"
check hal/panel  'skincap/hal/(sim|replay|libcamera|gpiod)/|libcamera/|gpiod' "another backend or a device library"
[ "$fail" = 0 ] && echo "layering: ok"
exit "$fail"
