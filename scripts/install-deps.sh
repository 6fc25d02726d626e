#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Installs what skincap needs on Debian 12, and only what is missing (idempotent).
#   scripts/install-deps.sh            host build, tests, benchmarks
#   scripts/install-deps.sh --arm64    also the aarch64 cross toolchain, qemu-user and the arm64 sysroot
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)

want_arm64=0
for a in "$@"; do
  case "$a" in
    --arm64) want_arm64=1 ;;
    -h|--help) sed -n '2,4p' "$0"; exit 0 ;;
    *) echo "install-deps.sh: unknown option '$a'" >&2; exit 2 ;;
  esac
done

# Host packages. Each is named here and in cmake/SkincapDeps.cmake's error messages.
host_pkgs=(
  build-essential cmake ninja-build pkg-config git file
  ccache          # the test command's trees share compiled objects (scripts/test.sh)
  clang clang-format clang-tidy libclang-rt-14-dev
  libopencv-dev libeigen3-dev libboost-dev libgpiod-dev libcamera-dev libsystemd-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libyaml-cpp-dev libspdlog-dev nlohmann-json3-dev
  libsodium-dev   # HMAC-SHA-256 and random challenges of the control channel (docs/control-protocol.md)
  python3-meshio  # a real PLY reader for the tests
  netpbm          # a real PGM reader for the take's PGM frames (pnmfile, pamtopnm: TakePgm.ReadByNetpbm in test_core_io_take)
  python3-yaml    # scripts/demo.sh reads skincapd's summary
  blender         # the exports in a real importer (test_tools_export_blender; ~79 MB download, ~415 MB installed)
  tshark          # the wire format's Wireshark dissector test (tools/wireshark/skincap.lua)
  systemd python3 # systemd-analyze, systemd-sysusers and the udev rule check (tests/systemd)
)
arm_pkgs=(g++-aarch64-linux-gnu qemu-user mmdebstrap)

pkgs=("${host_pkgs[@]}")
[ "$want_arm64" = 1 ] && pkgs+=("${arm_pkgs[@]}")

if [ -r /etc/os-release ] && ! grep -q '^VERSION_CODENAME=bookworm' /etc/os-release; then
  echo "install-deps.sh: warning: this is not Debian 12 (bookworm); package names may differ" >&2
fi

missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -gt 0 ]; then
  echo "install-deps.sh: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo=sudo
  # tshark's wireshark-common asks whether non-root users may capture: answer no, unattended.
  echo "wireshark-common wireshark-common/install-setuid boolean false" | $sudo debconf-set-selections
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "install-deps.sh: all ${#pkgs[@]} packages present"
fi

if [ "$want_arm64" = 1 ]; then
  "$here/../toolchain/make-sysroot.sh"
fi
