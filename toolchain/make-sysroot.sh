#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Makes the arm64 sysroot that toolchain/aarch64-linux-gnu.cmake builds against, from Debian 12's arm64
# packages (mmdebstrap --variant=extract: unpacked, no maintainer scripts run, no root filesystem booted).
# Idempotent: a stamp records the package list; a matching sysroot is reused.
#   SKINCAP_SYSROOT  where it goes (default /var/cache/skincap/sysroot-arm64-bookworm)
set -euo pipefail
sysroot=${SKINCAP_SYSROOT:-/var/cache/skincap/sysroot-arm64-bookworm}

# The same libraries the host build uses, for arm64. Multiarch cannot hold both architectures of
# libopencv-dev, hence a separate tree.
pkgs=libc6-dev,libstdc++-12-dev,libopencv-dev,libeigen3-dev,libboost-dev,libgpiod-dev,libcamera-dev,libsystemd-dev,libgtest-dev,libgmock-dev,libbenchmark-dev,libcli11-dev,libyaml-cpp-dev,libspdlog-dev,nlohmann-json3-dev,libsodium-dev
stamp_want="v1 bookworm arm64 $pkgs"

if [ -f "$sysroot/.skincap-sysroot" ] && [ "$(cat "$sysroot/.skincap-sysroot")" = "$stamp_want" ]; then
  echo "make-sysroot.sh: arm64 sysroot up to date at $sysroot"
  exit 0
fi

command -v mmdebstrap >/dev/null || { echo "make-sysroot.sh: mmdebstrap is missing (Debian package mmdebstrap)" >&2; exit 1; }
echo "make-sysroot.sh: making the arm64 sysroot at $sysroot (about 1.3 GB, a minute or two)"
parent=$(dirname "$sysroot")
mkdir -p "$parent"
tmp=$(mktemp -d "$parent/.sysroot.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
mmdebstrap --quiet --variant=extract --architectures=arm64 --include="$pkgs" bookworm "$tmp/root"

# update-alternatives never ran: make the links libopencv_core needs for BLAS/LAPACK.
lib="$tmp/root/usr/lib/aarch64-linux-gnu"
for l in blas/libblas.so.3 lapack/liblapack.so.3 blas/libblas.so lapack/liblapack.so; do
  [ -e "$lib/$l" ] && ln -sf "$l" "$lib/$(basename "$l")"
done
echo "$stamp_want" > "$tmp/root/.skincap-sysroot"

rm -rf "$sysroot"
mv "$tmp/root" "$sysroot"
echo "make-sysroot.sh: done"
