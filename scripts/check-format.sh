#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Fails when clang-format (the committed .clang-format) would change any tracked C++ file, or when a
# source file lacks its licence line (SPDX-License-Identifier: Apache-2.0 in its first lines; LICENSE).
set -euo pipefail
cd "$(dirname "$0")/.."
cf=$(command -v clang-format-14 || command -v clang-format || true)
[ -n "$cf" ] || { echo "check-format.sh: clang-format missing (Debian package clang-format)" >&2; exit 1; }
mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cpp' '*.hpp' '*.h' '*.cc')
bad=()
for f in "${files[@]}"; do
  [ -f "$f" ] || continue
  "$cf" --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ "${#bad[@]}" -gt 0 ]; then
  echo "check-format.sh: clang-format would change: ${bad[*]}" >&2
  echo "  fix with: $cf -i ${bad[*]}" >&2
  exit 1
fi
mapfile -t sources < <(git ls-files --cached --others --exclude-standard -- '*.cpp' '*.hpp' '*.h' \
  '*.sh' '*.py' '*.lua' '*.cmake' 'CMakeLists.txt' '*/CMakeLists.txt' .ci/run)
unlicensed=()
for f in "${sources[@]}"; do
  [ -f "$f" ] || continue
  head -n 3 "$f" | grep -q 'SPDX-License-Identifier: Apache-2.0' || unlicensed+=("$f")
done
if [ "${#unlicensed[@]}" -gt 0 ]; then
  echo "check-format.sh: no 'SPDX-License-Identifier: Apache-2.0' line in the first lines of: ${unlicensed[*]}" >&2
  exit 1
fi
echo "check-format.sh: ${#files[@]} files formatted, ${#sources[@]} sources licensed"
