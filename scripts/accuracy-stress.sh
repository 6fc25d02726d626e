#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# scripts/accuracy.sh --stress [SEEDS] [FRAMES] [FIRST]: for seeds FIRST..FIRST+SEEDS-1 (default
# 24 seeds from 1) a stress take of FRAMES frames (default 120; every scene parameter drawn from the
# seed, see the take's stress.yml),
# reconstructed and scored. Prints a Markdown table (one row per seed, then worst / mean) and the
# targets any seed missed. Progress goes to stderr; the takes stay in the output folder.
#   SKINCAP_ACCURACY_OUT  folder (default out/accuracy-stress-<date>-<time>)
# Score lines that `skincap score` does not print (yet) show as n/a.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${1:-24}
frames=${2:-120}
first=${3:-1}
[[ "$seeds" =~ ^[0-9]+$ && "$seeds" -ge 1 ]] || { echo "accuracy.sh --stress: SEEDS must be a positive integer, got '$seeds'" >&2; exit 2; }
[[ "$frames" =~ ^[0-9]+$ && "$frames" -ge 1 ]] || { echo "accuracy.sh --stress: FRAMES must be a positive integer, got '$frames'" >&2; exit 2; }
[[ "$first" =~ ^[0-9]+$ && "$first" -ge 1 ]] || { echo "accuracy.sh --stress: FIRST must be a positive integer, got '$first'" >&2; exit 2; }
last=$((first + seeds - 1))
out=${SKINCAP_ACCURACY_OUT:-out/accuracy-stress-$(date +%Y%m%d-%H%M%S)}
skincap=build/host/tools/skincap
[ -x "$skincap" ] || { cmake --preset host >/dev/null && cmake --build --preset host --target skincap; }
mkdir -p "$out"
for seed in $(seq "$first" "$last"); do
  echo "accuracy.sh --stress: seed $seed of $first..$last ($frames frames)" >&2
  d="$out/stress-$seed"
  rm -f "$d-failed"
  if ! "$skincap" sim --scenario stress --frames "$frames" --seed "$seed" --out "$d-take" >"$d-sim.log" 2>&1; then
    echo sim >"$d-failed"; continue
  fi
  if ! "$skincap" reconstruct --take "$d-take" --out "$d-mesh" >"$d-reconstruct.log" 2>&1; then
    echo reconstruct >"$d-failed"; continue
  fi
  "$skincap" score --take "$d-take" --recon "$d-mesh" >"$d-score.txt" 2>"$d-score.log" || echo score >"$d-failed"
done
python3 - "$out" "$first" "$last" "$frames" <<'PY'
import math, os, re, sys
out, first, last, frames = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
F = r"([-+0-9.eE]+|nan|inf)"
BANDS = [("<=45", "≤45°"), ("45-60", "45–60°"), ("60-70", "60–70°"), ("70-75", "70–75°"),
         ("<=60", "≤60°")]

EMPTY = "none"

def num(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return None

def pct(v):
    # Shares: fractions in [0, 1] (percent if a score prints them above 1).
    return None if v is None else (100.0 * v if v <= 1.0 else v)

def read(path):
    try:
        return open(path).read()
    except OSError:
        return ""

rows = []
for seed in range(first, last + 1):
    d = os.path.join(out, f"stress-{seed}")
    r = {"seed": seed, "failed": read(d + "-failed").strip()}
    y = read(d + "-take/stress.yml")
    def key(k, i=None):
        m = re.search(rf"^{k}:\s*(.*)$", y, re.M)
        if not m:
            return None
        v = m.group(1).strip()
        if i is not None:
            parts = v.strip("[]").split(",")
            return num(parts[i]) if i < len(parts) else None
        return num(v)
    r["square"] = key("square_mm")
    r["k1"] = (key("k1", 0), key("k1", 1))
    w, h = key("image_width"), key("image_height")
    r["res"] = f"{int(w)}x{int(h)}" if w and h else None
    r["blur"], r["noise"] = key("blur_sigma_px"), key("noise_sigma")
    dist = key("distance_mm")
    r["dist"] = dist / 1000.0 if dist else None
    t = read(d + "-score.txt")
    for b, _ in BANDS:
        m = re.search(rf"^angle {re.escape(b)}: visible (\d+) reported {F} worst {F} rmse_mm {F}", t, re.M)
        r[b] = (pct(num(m.group(2))), pct(num(m.group(3))), num(m.group(4))) if m else (None, None, None)
        # The state-0 share; with none in state 0 (all at reduced precision, state 1) the band has
        # no state-0 RMSE: EMPTY, shown as "none", neither met nor missed.
        m = re.search(rf"^angle {re.escape(b)}: visible (\d+) .* state0 {F}", t, re.M)
        r[b + " s0"] = pct(num(m.group(2))) if m else None
        r[b + " n0"] = int(m.group(1)) * num(m.group(2)) if m else None  # state-0 corner-frames
        if m and int(m.group(1)) > 0 and num(m.group(2)) == 0:
            r[b] = (r[b][0], r[b][1], EMPTY)
        m = re.search(rf"^angle {re.escape(b)}: .* whole_x {F} reported_of_whole_x {F}", t, re.M)
        r[b + " x"] = (pct(num(m.group(1))), pct(num(m.group(2)))) if m else (None, None)
    # 60-75 degrees pooled (the issue's band for the 0.3 mm target): from the two bands' RMSE
    # and state-0 counts.
    n1, n2 = r["60-70 n0"], r["70-75 n0"]
    if n1 is None or n2 is None or r["60-70"][2] is None or r["70-75"][2] is None:
        r["60-75"] = None
    elif n1 + n2 < 0.5:
        r["60-75"] = EMPTY
    else:
        e1 = 0.0 if r["60-70"][2] is EMPTY else r["60-70"][2]
        e2 = 0.0 if r["70-75"][2] is EMPTY else r["70-75"][2]
        r["60-75"] = math.sqrt((e1 * e1 * n1 + e2 * e2 * n2) / (n1 + n2))
    m = re.search(rf"^join delay: corners (\d+) mean {F} max (\d+) never (\d+)", t, re.M)
    r["join"] = num(m.group(2)) if m else None
    m = re.search(r"^identity errors: (\d+)", t, re.M)
    r["ident"] = int(m.group(1)) if m else None
    m = re.search(rf"^0 two views\s+(\d+)\s+{F}\s+{F}\s+{F}", t, re.M)
    r["rmse"] = num(m.group(2)) if m else None
    rows.append(r)

def f(v, fmt):
    if v is EMPTY:
        return EMPTY
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

cols = ["seed", "square [mm]", "k1 L / R", "res", "blur [px]", "noise", "dist [m]",
        "≤60° mean", "≤60° worst", "45–60° mean", "60–70° mean", "70–75° mean",
        "join delay mean [frames]", "identity errors", "state-0 RMSE ≤60° [mm]",
        "60–70° [mm]", "70–75° [mm]", "60–75° [mm]", "state-0 RMSE all [mm]",
        "state-0 share ≤60° / 60–70° / 70–75°",
        "60–70° whole X / reported of those", "70–75° whole X / reported of those"]
print(f"stress scenario, seeds {first}..{last}, {frames} frames each; shares in % of the visible corners")
print("(whole X: the share of them whose four squares reach 8 px from the corner in both images, "
      "what a ring detector can see, and the share of those reported)")
print()
print("| " + " | ".join(cols) + " |")
print("|" + "---|" * len(cols))
for r in rows:
    k1 = f"{f(r['k1'][0], '.3f')} / {f(r['k1'][1], '.3f')}"
    cells = [str(r["seed"]) + (f" ({r['failed']} failed)" if r["failed"] else ""),
             f(r["square"], ".1f"), k1, r["res"] or "n/a", f(r["blur"], ".2f"), f(r["noise"], ".2f"),
             f(r["dist"], ".2f"),
             f(r["<=60"][0], ".2f"), f(r["<=60"][1], ".2f"), f(r["45-60"][0], ".2f"),
             f(r["60-70"][0], ".2f"), f(r["70-75"][0], ".2f"),
             f(r["join"], ".2f"), f(r["ident"], "d"), f(r["<=60"][2], ".4f"),
             f(r["60-70"][2], ".4f"), f(r["70-75"][2], ".4f"), f(r["60-75"], ".4f"),
             f(r["rmse"], ".4f"),
             " / ".join(f(r[b + " s0"], ".1f") for b in ("<=60", "60-70", "70-75")),
             f"{f(r['60-70 x'][0], '.1f')} / {f(r['60-70 x'][1], '.1f')}",
             f"{f(r['70-75 x'][0], '.1f')} / {f(r['70-75 x'][1], '.1f')}"]
    print("| " + " | ".join(cells) + " |")

def agg(vals, worst, fmt, worst_fmt=None):
    v = [x for x in vals if x is not None and x is not EMPTY and not math.isnan(x)]
    if not v:
        return "n/a"
    return f"{format(worst(v), worst_fmt or fmt)} / {format(sum(v) / len(v), fmt)}"

summary = ["worst / mean", "", "", "", "", "", "",
           agg([r["<=60"][0] for r in rows], min, ".2f"), agg([r["<=60"][1] for r in rows], min, ".2f"),
           agg([r["45-60"][0] for r in rows], min, ".2f"),
           agg([r["60-70"][0] for r in rows], min, ".2f"), agg([r["70-75"][0] for r in rows], min, ".2f"),
           agg([r["join"] for r in rows], max, ".2f"), agg([r["ident"] for r in rows], max, ".1f", "d"),
           agg([r["<=60"][2] for r in rows], max, ".4f"), agg([r["60-70"][2] for r in rows], max, ".4f"),
           agg([r["70-75"][2] for r in rows], max, ".4f"), agg([r["60-75"] for r in rows], max, ".4f"),
           agg([r["rmse"] for r in rows], max, ".4f"),
           " / ".join(agg([r[b + " s0"] for r in rows], min, ".1f") for b in ("<=60", "60-70", "70-75")),
           agg([r["60-70 x"][0] for r in rows], min, ".1f"), agg([r["70-75 x"][0] for r in rows], min, ".1f")]
print("| " + " | ".join(summary) + " |")
print()

# Targets, per seed: <=60 degrees >= 99.5 % mean and >= 98 % in the worst frame, 60-70 >= 90 %,
# 70-75 >= 50 %, join delay <= 1 frame, no identity errors, state-0 RMSE <= 0.1 mm at <= 60
# degrees and <= 0.3 mm at 60-75 (the two bands pooled; each band's is in the table).
targets = [
    ("≤60° mean ≥ 99.5%", lambda r: [r["<=60"][0]], lambda v: v >= 99.5),
    ("≤60° worst ≥ 98%", lambda r: [r["<=60"][1]], lambda v: v >= 98.0),
    ("60–70° mean ≥ 90%", lambda r: [r["60-70"][0]], lambda v: v >= 90.0),
    ("70–75° mean ≥ 50%", lambda r: [r["70-75"][0]], lambda v: v >= 50.0),
    ("join delay ≤ 1", lambda r: [r["join"]], lambda v: v <= 1.0),
    ("identity errors 0", lambda r: [r["ident"]], lambda v: v == 0),
    ("state-0 RMSE ≤60° ≤ 0.1 mm", lambda r: [r["<=60"][2]], lambda v: v <= 0.1),
    ("state-0 RMSE 60–75° ≤ 0.3 mm", lambda r: [r["60-75"]], lambda v: v <= 0.3),
]
failed, unmeasured, empty = [], [], []
for name, get, ok in targets:
    bad, na, none = [], [], []
    for r in rows:
        vals = get(r)
        if any(v is EMPTY for v in vals):
            none.append(r["seed"])
            vals = [v for v in vals if v is not EMPTY]
        if any(v is None or (isinstance(v, float) and math.isnan(v)) for v in vals):
            na.append(r["seed"])
        elif not all(ok(round(v, 6)) for v in vals):
            bad.append(r["seed"])
    if bad:
        failed.append(f"{name} (seeds {', '.join(map(str, bad))})")
    if none:
        empty.append(f"{name} (seeds {', '.join(map(str, none))})")
    if na:
        unmeasured.append(f"{name} ({len(na)} of {len(rows)} seeds)")
crashed = [f"{r['seed']} ({r['failed']})" for r in rows if r["failed"]]
print("targets failed: " + ("; ".join(failed) if failed else "none"))
if empty:
    print("bands with no state-0 corner (every one reported in state 1, reduced precision): " +
          "; ".join(empty))
if unmeasured:
    print("targets not measured (n/a): " + "; ".join(unmeasured))
if crashed:
    print("seeds whose run failed: " + ", ".join(crashed))
PY
