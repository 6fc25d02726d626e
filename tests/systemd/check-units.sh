#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Checks of systemd/ (ctest, tests/systemd/CMakeLists.txt). PID 1 is not systemd on the build
# machines, so everything is offline: unit files are read, never loaded.
#   check-units.sh verify   SYSTEMD_DIR   systemd-analyze verify; any output on stderr fails
#   check-units.sh security SYSTEMD_DIR   systemd-analyze security --offline: exposure <= 2.0
#   check-units.sh sysusers SYSTEMD_DIR   systemd-sysusers --dry-run into an empty root
#   check-units.sh udev     SYSTEMD_DIR   syntax of the udev rules (check_udev_rules.py)
#   check-units.sh selftest SYSTEMD_DIR   each check above fails on a broken copy of the files
set -euo pipefail
mode=$1
dir=$(cd "$2" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
unit="$dir/skincapd.service"
max_exposure=2.0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

need() {
  command -v "$1" >/dev/null || { echo "check-units.sh: $1 missing (Debian package $2)" >&2; exit 1; }
}

# verify checks that ExecStart's binary exists and is executable; skincapd is not installed here.
# A copy with the daemon's path replaced by /bin/true is verified; the substitution must happen
# exactly once, so the copy is the unit with only that line changed.
unit_copy() {
  local n
  n=$(grep -c '^ExecStart=/usr/bin/skincapd ' "$unit" || true)
  [ "$n" = 1 ] || { echo "check-units.sh: expected one 'ExecStart=/usr/bin/skincapd ...' in $unit" >&2; exit 1; }
  sed 's|^ExecStart=/usr/bin/skincapd |ExecStart=/bin/true |' "$unit" > "$tmp/skincapd.service"
}

case "$mode" in
  verify)
    need systemd-analyze systemd
    unit_copy
    # systemd-analyze verify exits 0 on unknown keys and bad values: they only show on stderr.
    set +e
    systemd-analyze verify --man=no "$tmp/skincapd.service" 2> "$tmp/err"
    rc=$?
    set -e
    if [ "$rc" != 0 ] || [ -s "$tmp/err" ]; then
      echo "systemd-analyze verify: exit $rc, stderr:" >&2
      sed "s|$tmp/|$dir/|" "$tmp/err" >&2
      exit 1
    fi
    echo "systemd-analyze verify: skincapd.service ok"
    ;;
  security)
    need systemd-analyze systemd
    unit_copy
    set +e
    # --threshold is the exposure x 10; the parsed figure is checked below as well.
    systemd-analyze security --offline=true --threshold=20 --no-pager "$tmp/skincapd.service" \
      > "$tmp/out" 2> "$tmp/err"
    rc=$?
    set -e
    # The settings that still count (rows ending in their share of the exposure).
    awk '$NF ~ /^[0-9]+\.[0-9]+$/ && !/Overall/' "$tmp/out"
    line=$(grep 'Overall exposure level' "$tmp/out" || true)
    exposure=$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p' <<< "$line")
    if [ -z "$exposure" ]; then
      echo "systemd-analyze security: no exposure level in its output (exit $rc):" >&2
      cat "$tmp/out" "$tmp/err" >&2
      exit 1
    fi
    echo "systemd-analyze security: skincapd.service exposure $exposure (max $max_exposure)"
    if [ -s "$tmp/err" ]; then
      echo "systemd-analyze security: stderr:" >&2; cat "$tmp/err" >&2; exit 1
    fi
    awk -v e="$exposure" -v m="$max_exposure" 'BEGIN { exit !(e <= m) }' || exit 1
    [ "$rc" = 0 ] || { echo "systemd-analyze security: exit $rc" >&2; exit 1; }
    ;;
  sysusers)
    need systemd-sysusers systemd
    mkdir -p "$tmp/root/etc"
    set +e
    systemd-sysusers --dry-run --root="$tmp/root" "$dir/sysusers.d/skincap.conf" > "$tmp/out" 2>&1
    rc=$?
    set -e
    cat "$tmp/out"
    # Its log lines are what it would do; anything else (a parse error, "ignoring") fails.
    if [ "$rc" != 0 ] || grep -Ev "^(Creating (user|group) '|Would write /etc/)" "$tmp/out" >&2; then
      echo "systemd-sysusers --dry-run: exit $rc or unexpected output" >&2
      exit 1
    fi
    grep -q "^Creating user 'skincap'" "$tmp/out" || { echo "no user skincap created" >&2; exit 1; }
    grep -q "^Creating group 'gpio'" "$tmp/out" || { echo "no group gpio created" >&2; exit 1; }
    # The unit's User=, Group= and SupplementaryGroups= are what the sysusers file provides.
    for g in $(sed -n 's/^SupplementaryGroups=//p;s/^Group=//p' "$unit"); do
      grep -Eq "^(g|u) +$g |^m +[^ ]+ +$g\$" "$dir/sysusers.d/skincap.conf" ||
        { echo "group $g of skincapd.service is not in sysusers.d/skincap.conf" >&2; exit 1; }
    done
    user=$(sed -n 's/^User=//p' "$unit")
    grep -Eq "^u +$user " "$dir/sysusers.d/skincap.conf" ||
      { echo "user $user of skincapd.service is not in sysusers.d/skincap.conf" >&2; exit 1; }
    ;;
  udev)
    need python3 python3
    if udevadm verify --help >/dev/null 2>&1; then  # systemd >= 253
      udevadm verify "$dir"/udev/*.rules
    fi
    python3 "$here/check_udev_rules.py" "$dir"/udev/*.rules --sysusers "$dir"/sysusers.d/*.conf
    ;;
  selftest)
    # A check that cannot fail checks nothing: break each file the way its check must notice.
    broken() {  # broken MODE SED-EXPR FILE: a copy of $dir with FILE edited must fail MODE
      rm -rf "$tmp/b" && cp -r "$dir" "$tmp/b" && sed -i "$2" "$tmp/b/$3"
      if "$0" "$1" "$tmp/b" >/dev/null 2>&1; then
        echo "selftest: '$1' passed with $3 edited by '$2'" >&2; exit 1
      fi
      echo "selftest: '$1' fails with $3 edited by '$2': ok"
    }
    broken verify 's/^ProtectSystem=strict/ProtectSystm=strict/' skincapd.service
    broken verify 's/^WatchdogSec=5s/WatchdogSec=five/' skincapd.service
    broken security 's/^CapabilityBoundingSet=$/CapabilityBoundingSet=CAP_SYS_ADMIN CAP_NET_ADMIN/; /^PrivateUsers=/d; /^ProtectSystem=/d; /^SystemCallFilter=/d; /^RestrictNamespaces=/d; /^ProtectKernel/d; /^User=/d' skincapd.service
    broken sysusers 's/^u skincap -/u skincap notanumber/' sysusers.d/skincap.conf
    broken sysusers 's/^SupplementaryGroups=video gpio/SupplementaryGroups=video gpio dialout/' skincapd.service
    broken udev 's/GROUP="gpio"/GROUP=="gpio"/' udev/60-skincap.rules
    broken udev 's/MODE="0660"/MODE="rw"/' udev/60-skincap.rules
    ;;
  *)
    echo "check-units.sh: unknown mode '$mode'" >&2; exit 2 ;;
esac
