#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The test command (README.md; .ci/run runs exactly this): installs what is missing, checks formatting,
# builds the host, host-minimal (no device backends), sanitizer, aarch64 and fuzz trees (host and
# aarch64 with the benchmarks), and runs every test suite (the aarch64 one under qemu-user).
#   scripts/test.sh [PRESET ...]     default: host host-minimal host-asan aarch64 fuzz
set -euo pipefail
cd "$(dirname "$0")/.."
presets=("$@")
[ "${#presets[@]}" -gt 0 ] || presets=(host host-minimal host-asan aarch64 fuzz)

t0=$(date +%s)
stamp() { printf '[%4ds] %s\n' $(( $(date +%s) - t0 )) "$*"; }

arm=""
for p in "${presets[@]}"; do [ "$p" = aarch64 ] && arm=--arm64; done
stamp "dependencies"
scripts/install-deps.sh $arm
stamp "format"
scripts/check-format.sh

# ccache, with its cache inside build/: the host-minimal tree compiles mostly the same sources with
# the same flags as host, so it costs little more than its configure and link (relative paths:
# CCACHE_BASEDIR; every tree is build/<preset>, so the object paths match).
if command -v ccache >/dev/null; then
  export CMAKE_C_COMPILER_LAUNCHER=ccache CMAKE_CXX_COMPILER_LAUNCHER=ccache
  export CCACHE_DIR=${CCACHE_DIR:-$PWD/build/ccache} CCACHE_BASEDIR=$PWD CCACHE_NOHASHDIR=1
  mkdir -p build; ccache --zero-stats >/dev/null
fi

# Below this much free disk, each tree is pruned once its tests have run (below).
SKINCAP_TEST_MIN_FREE_GIB=${SKINCAP_TEST_MIN_FREE_GIB:-10}
jobs=${SKINCAP_TEST_JOBS:-$(nproc)}
passed=0 failed=0 status=0
for p in "${presets[@]}"; do
  stamp "configure $p"; mkdir -p build
  cmake --preset "$p" >"build/$p.configure.log" 2>&1 || { cat "build/$p.configure.log"; exit 1; }
  rm -f "build/$p.configure.log"
  stamp "build $p"
  cmake --build --preset "$p"
  if [ "$p" = aarch64 ]; then
    # The aarch64 tests are ARM binaries, run by qemu-user: show it.
    find build/aarch64/tests -maxdepth 2 -type f -name 'test_*' -perm -u+x | head -n 3 | xargs -r file
  fi
  stamp "test $p"
  log="build/$p/ctest.log"
  # As many tests at once as the machine has cores (SKINCAP_TEST_JOBS): the tests are
  # independent (own ports, own folders) and most use one core; serial, the sanitizer tree alone
  # took 15 minutes.
  if ctest --preset "$p" -j "$jobs" 2>&1 | tee "$log"; then :; else status=1; fi
  line=$(grep -E 'tests passed, [0-9]+ tests failed out of [0-9]+' "$log" | tail -n 1 || true)
  if [ -n "$line" ]; then
    total=$(sed -E 's/.* out of ([0-9]+).*/\1/' <<<"$line")
    nfail=$(sed -E 's/.* ([0-9]+) tests failed.*/\1/' <<<"$line")
    passed=$((passed + total - nfail)); failed=$((failed + nfail))
  else
    status=1
  fi
  # A tree's build is most of the disk this command uses (about 1.5 GiB each, 2.7 GiB under ASan):
  # on a nearly full disk, a tree whose tests have run is removed but for its ctest log, so the
  # next one can link (a CI run once failed in the aarch64 link, "No space left on device").
  free_kib=$(df -Pk build | awk 'NR == 2 { print $4 }')
  if [ "${free_kib:-0}" -lt $((SKINCAP_TEST_MIN_FREE_GIB * 1024 * 1024)) ]; then
    stamp "prune build/$p: $((free_kib / 1024 / 1024)) GiB free, under ${SKINCAP_TEST_MIN_FREE_GIB} GiB"
    find "build/$p" -mindepth 1 -maxdepth 1 ! -name ctest.log -exec rm -rf {} +
  fi
done
stamp "done"
command -v ccache >/dev/null && ccache --show-stats 2>/dev/null | grep -iE 'hits|misses' | head -n 3 || true
echo "all presets (${presets[*]}): $passed passed, $failed failed"
exit "$status"
