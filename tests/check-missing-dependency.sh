#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# A missing dependency must stop configuration with a message naming the Debian package. CMake's
# CMAKE_DISABLE_FIND_PACKAGE_<name> makes find_package behave as if the package were not installed.
#   check-missing-dependency.sh <source-dir> <scratch-dir> <PackageName> <debian-package>
set -u
src=$1 scratch=$2 pkg=$3 deb=$4
rm -rf "$scratch"; mkdir -p "$scratch"
out=$(cmake -S "$src" -B "$scratch" -G Ninja -DCMAKE_DISABLE_FIND_PACKAGE_"$pkg"=TRUE 2>&1)
rc=$?
rm -rf "$scratch"
if [ "$rc" -eq 0 ]; then echo "configuration succeeded without $pkg"; exit 1; fi
if ! tr -s " \n" "  " <<<"$out" | grep -q "install Debian package $deb"; then
  echo "configuration failed without naming $deb:"; echo "$out" | tail -n 20; exit 1
fi
echo "without $pkg: configuration stops and names $deb"
