#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# README's main command: installs what is missing, builds, starts skincapd in simulation (sim
# trigger and sim cameras rendering the occlusion scenario, then the box's own pairing, core and
# publisher) streaming over loopback to `skincap recv` for a bounded number of frames, and prints
# the end-to-end figures: frames captured, paired, reconstructed, published and received, loss,
# latency, and accuracy against the simulator's ground truth. The received PLY frames and the raw
# take skincapd recorded stay in the folder it prints.
#   SKINCAP_DEMO_OUT     folder for the results (default out/demo-<date>-<time>)
#   SKINCAP_DEMO_FRAMES  trigger pulses (default 600: 10 s at 60 Hz)
#   SKINCAP_DEMO_PORT    UDP port on 127.0.0.1 (default 9870)
#   SKINCAP_DEMO_RECORD_FORMAT  the take's frames: pgm (default: 3.2 MB a pair, 1.9 GB for 600
#                        frames, keeps up at 60 Hz) or png (~1.1 MB a pair; here the recorder keeps
#                        about a quarter of the pairs and counts the rest)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake --preset host >/dev/null
cmake --build --preset host --target skincapd skincap
out=${SKINCAP_DEMO_OUT:-out/demo-$(date +%Y%m%d-%H%M%S)}
frames=${SKINCAP_DEMO_FRAMES:-600}
port=${SKINCAP_DEMO_PORT:-9870}
mkdir -p "$out"
out=$(cd "$out" && pwd)
bin=build/host
cat >"$out/skincapd.yml" <<YML
backend: sim
sim: {scenario: occlusion, seed: 3, prerender_frames: 120}
stream: {destination: '127.0.0.1:$port'}
state_dir: '$out/state'
record_dir: '$out/takes'
record_at_start: true
record_format: ${SKINCAP_DEMO_RECORD_FORMAT:-pgm}
health_period_ms: 2000
YML
# recv runs until skincapd has ended (then SIGTERM); --seconds only bounds a run that hangs.
$bin/tools/skincap recv --listen "127.0.0.1:$port" --out "$out/received" \
  --seconds $((frames / 60 + 300)) >"$out/recv.log" 2>&1 &
recv_pid=$!
trap 'kill $recv_pid 2>/dev/null || true' EXIT
sleep 0.5
$bin/firmware/skincapd --config "$out/skincapd.yml" --frames "$frames" --summary "$out/skincapd-summary.yml"
sleep 0.5  # the last datagrams in flight
kill -TERM $recv_pid
wait $recv_pid || { echo "demo: skincap recv failed:"; cat "$out/recv.log"; exit 1; }
trap - EXIT
/usr/bin/python3 - "$out" <<'PY'
import json, sys, yaml
out = sys.argv[1]
d = yaml.safe_load(open(f"{out}/skincapd-summary.yml"))
r = json.load(open(f"{out}/received/summary.json"))
fr, lat = r["frames"], r.get("latency_ms", {})
print("demo: end to end (skincapd in simulation -> UDP on loopback -> skincap recv)")
print(f"  captured   {d['triggers']} trigger pulses, {d['frames_left']} left / {d['frames_right']} right frames "
      f"({d['camera_drops']} dropped in the cameras)")
print(f"  paired     {d['paired']} ({d['unpaired']} unpaired)")
print(f"  tracked    {d['tracked']} mesh frames of {d['vertices']} vertices ({d['core_drops']} dropped "
      f"before the core, {d['untracked']} before the rest pose was learned, {d['track_errors']} errors; "
      f"core step {d['track_ms_mean']:.2f} ms)")
print(f"  published  {d['published']} ({d['publish_failures']} send failures)")
print(f"  received   {fr['complete']} complete, {fr['partial']} partial, {fr['lost']} lost")
nan, t2c = float('nan'), d['trigger_to_capture_ms']
print(f"  latency    trigger -> received: mean {lat.get('mean', nan) + t2c:.2f} ms, "
      f"p99 {lat.get('p99', nan) + t2c:.2f} ms, all frames (skincap recv's capture (mid-exposure) -> "
      f"received, mean {lat.get('mean', nan):.2f} ms p99 {lat.get('p99', nan):.2f} ms, plus skincapd's "
      f"trigger -> mid-exposure, {t2c:.2f} ms)")
print(f"             trigger -> sent (skincapd): mean {d['latency_mean_ms']:.2f} ms, p50 "
      f"{d['latency_p50_ms']:.2f} ms, p99 {d['latency_p99_ms']:.2f} ms, max {d['latency_max_ms']:.2f} ms "
      f"(the rest pose's own frame waits for its learning)")
print(f"  accuracy   state-0 RMSE {d['state0_rmse_mm']:.4f} mm, coverage {d['coverage']:.4f}, "
      f"identity errors {d['identity_errors']} ({d['scored_frames']} frames against the ground truth)")
print(f"  recorded   {d['recorded']} pairs ({d['record_dropped']} dropped by the recorder)")
PY
echo "demo: received PLY frames   $out/received"
echo "demo: recorded raw take     $(ls -d "$out"/takes/* | head -1)"
echo "demo: skincapd summary      $out/skincapd-summary.yml"
