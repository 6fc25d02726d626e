#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
"""Syntax check of udev rules files (udev(7)): systemd 252 has no `udevadm verify` (253 does).

Each rule is comma-separated KEY[{attr}]OP"value" pairs; match keys take == or !=, assignment keys
=, +=, -= or :=; GROUP= must name a group the sysusers files create or a Debian system group; MODE=
must be octal. Exits 1 naming file, line and pair for anything else.
  check_udev_rules.py RULES... [--sysusers FILE...]
"""
import re
import sys

MATCH = {"ACTION", "DEVPATH", "KERNEL", "KERNELS", "NAME", "SYMLINK", "SUBSYSTEM", "SUBSYSTEMS",
         "DRIVER", "DRIVERS", "ATTR", "ATTRS", "SYSCTL", "ENV", "CONST", "TAG", "TAGS", "TEST",
         "PROGRAM", "RESULT"}
ASSIGN = {"NAME", "SYMLINK", "OWNER", "GROUP", "MODE", "SECLABEL", "ATTR", "SYSCTL", "ENV", "TAG",
          "RUN", "LABEL", "GOTO", "IMPORT", "OPTIONS"}
WITH_ATTR = {"ATTR", "ATTRS", "SYSCTL", "ENV", "CONST", "TEST", "SECLABEL", "RUN", "IMPORT"}
DEBIAN_GROUPS = {"root", "video", "audio", "plugdev", "dialout", "input", "render", "kvm", "disk"}
PAIR = re.compile(r'^([A-Z_]+)(\{[^}]+\})?(==|!=|\+=|-=|:=|=)"([^"]*)"$')


def split_pairs(line):
    out, cur, quoted = [], "", False
    for ch in line:
        if ch == '"':
            quoted = not quoted
        if ch == "," and not quoted:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    out.append(cur.strip())
    return out, quoted


def main(argv):
    rules, sysusers = [], []
    target = rules
    for a in argv:
        if a == "--sysusers":
            target = sysusers
        else:
            target.append(a)
    groups = set(DEBIAN_GROUPS)
    for f in sysusers:
        for line in open(f, encoding="utf-8"):
            parts = line.split()
            if len(parts) >= 2 and parts[0] in ("g", "u"):
                groups.add(parts[1])
            if len(parts) >= 3 and parts[0] == "m":
                groups.add(parts[2])
    errors = []
    for f in rules:
        n_rules = 0
        for n, raw in enumerate(open(f, encoding="utf-8"), 1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            if raw.rstrip("\n").endswith("\\"):
                errors.append(f"{f}:{n}: line continuations are not checked; keep rules on one line")
                continue
            pairs, open_quote = split_pairs(line)
            if open_quote:
                errors.append(f"{f}:{n}: unterminated quote")
                continue
            has_match = False
            for p in pairs:
                m = PAIR.match(p)
                if not m:
                    errors.append(f"{f}:{n}: not KEY[{{attr}}]OP\"value\": '{p}'")
                    continue
                key, attr, op, value = m.groups()
                if attr and key not in WITH_ATTR:
                    errors.append(f"{f}:{n}: {key} takes no {{attribute}}")
                if key in WITH_ATTR and not attr and key not in ("IMPORT", "RUN", "TEST"):
                    errors.append(f"{f}:{n}: {key} needs an {{attribute}}")
                if op in ("==", "!="):
                    has_match = True
                    if key not in MATCH:
                        errors.append(f"{f}:{n}: {key} cannot be matched ({op})")
                elif key not in ASSIGN:
                    errors.append(f"{f}:{n}: {key} cannot be assigned ({op})")
                if key == "GROUP" and op != "==" and value not in groups:
                    errors.append(f"{f}:{n}: GROUP=\"{value}\" is not created by the sysusers "
                                  f"files nor a Debian system group")
                if key == "MODE" and not re.fullmatch(r"0?[0-7]{3,4}", value):
                    errors.append(f"{f}:{n}: MODE=\"{value}\" is not octal")
            if not has_match:
                errors.append(f"{f}:{n}: a rule without a match applies to every device")
            n_rules += 1
        if n_rules == 0:
            errors.append(f"{f}: no rules")
    for e in errors:
        print(e, file=sys.stderr)
    if not errors:
        print(f"udev rules: {len(rules)} file(s) ok")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
