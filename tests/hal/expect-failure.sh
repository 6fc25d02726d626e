#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Runs a command that must fail: passes when it exits non-zero and its output (stdout + stderr)
# matches REGEX (grep -E). For error paths of programs, e.g. skincap-camcheck without a camera.
#   expect-failure.sh REGEX COMMAND [ARGS...]
set -uo pipefail
regex=$1
shift
out=$("$@" 2>&1)
rc=$?
printf '%s\n' "$out"
if [ "$rc" = 0 ]; then
  echo "expect-failure.sh: '$*' exited 0" >&2
  exit 1
fi
if ! grep -Eq -- "$regex" <<< "$out"; then
  echo "expect-failure.sh: '$*' exited $rc, but its output does not match /$regex/" >&2
  exit 1
fi
echo "expect-failure.sh: exit $rc with /$regex/: ok"
