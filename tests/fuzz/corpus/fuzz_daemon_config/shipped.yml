# skincapd configuration (installed as /etc/skincap/skincapd.yml). Every key is optional; the
# values below are the defaults. Unknown keys and bad values stop the daemon with the key named.

# sim: simulated trigger and cameras rendering the suit scene (the host-side build of the box).
# hardware: libcamera cameras and the gpiod trigger.
backend: sim

sim:
  scenario: occlusion      # rest, bulge, occlusion, fast, flexion
  seed: 3
  square_mm: 20            # checker square of the simulated suit at rest [mm]
  prerender_frames: 240    # rendered ahead of time, then played forwards and backwards
  readout_us: 0            # a frame is handed over this long after its exposure ends (readout)

cameras:
  left: ""                 # libcamera camera id or model of the left view (hardware)
  right: ""
  width_px: 1456           # IMX296
  height_px: 1088
  exposure_us: 4000        # also the trigger's low pulse width (+14.26 us on the IMX296)
  gain: 1.0
  buffers: 6               # frame buffers per camera
  timeout_ms: 1000         # a camera silent this long is restarted (counted)
  calibration: ""          # stereo calibration YAML from `skincap calibrate` (hardware)

trigger:
  role: master             # master: drive the line; slave: timestamp an external trigger
  chip: gpiochip0
  line: 17
  rate_hz: 60

stream:
  destination: 127.0.0.1:9870   # workstation ADDR:PORT, unicast or an IPv4 multicast group
  interface_address: ""         # multicast: IPv4 address of the outbound interface
  box_name: skincap             # in the stream's announce and the recorded take's name
  keyframe_interval: 60         # frames between keyframes (topology repeated)

queues:
  pairs: 4                 # stereo pairs waiting for the core; the oldest is dropped when full
  record: 16               # pairs waiting for the recorder; the oldest is dropped when full

state_dir: /var/lib/skincap   # rest_model.yml: a restart resumes without a new rest pose
record_dir: ""                # non-empty: record the raw take (take format) below this folder
health_period_ms: 5000        # health line to the journal and systemd STATUS=
max_frames: 0                 # stop after this many trigger pulses (0: until SIGTERM)
