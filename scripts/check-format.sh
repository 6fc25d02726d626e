#!/usr/bin/env bash
# Fails when clang-format (the committed .clang-format) would change any tracked C++ file.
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
echo "check-format.sh: ${#files[@]} files formatted"
