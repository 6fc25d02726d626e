# skincapd configuration (installed as /etc/skincap/skincapd.yml). Every key is optional; the
# values below are the defaults. Unknown keys and bad values stop the daemon with the key named.

# sim: simulated trigger and cameras rendering the suit scene (the host-side build of the box).
# hardware: libcamera cameras and the gpiod trigger.
backend: sim

sim:
  scenario: occlusion      # rest, bulge, occlusion, fast, flexion, seam
  seed: 3
  square_mm: 20            # checker square of the simulated suit at rest [mm]
  prerender_frames: 240    # rendered ahead of time, then played forwards and backwards
  readout_us: 0            # a frame is handed over this long after its exposure ends (readout)
  faults:                  # simulated device faults, for tests (all off)
    drop_probability: 0    # each camera loses a frame with this probability
    stall_left_at: 0       # the left camera ignores the triggers from this pulse ...
    stall_frames: 0        # ... for this many pulses (120: 2 s at 60 Hz)
    jitter_us: 0           # trigger edges uniform within +- this of their slot

cameras:
  left: ""                 # libcamera camera id or model of the left view (hardware)
  right: ""
  width_px: 1456           # IMX296
  height_px: 1088
  exposure_us: 4000        # also the trigger's low pulse width (+14.26 us on the IMX296)
  gain: 1.0
  buffers: 12              # frame buffers per camera (more than queues.pairs: queued pairs hold them)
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
  pairs: 8                 # stereo pairs waiting for the core (learning the rest pose takes ~5 frames); the oldest is dropped when full
  record: 16               # pairs waiting for the recorder; the oldest is dropped when full

rest:
  at_start: learn          # no rest model in state_dir: learn from the first pair showing the fabric
                           # (learn), or wait for `skincap ctl rest` / a short press (wait: on set,
                           # where the actor takes the rest pose when asked)
  attempt_ms: 2000         # an asked rest capture tries the pairs of this long before it fails

tracking_state:
  save_period_ms: 1000     # the tracker's state (lattice, last positions) to state_dir; 0: never
  resume_max_age_s: 10     # at start, a saved state younger than this is resumed (a restart after
                           # a crash); an older one is a pose long left: start from the rest model

control:                   # the authenticated command channel (docs/control-protocol.md)
  key_file: ""             # 64 hex digits, mode 0600 (`skincap ctl keygen`); "": port not opened
  listen: 0.0.0.0:9871     # TCP ADDR:PORT (port 0: any free port, logged at start)

panel:                     # push button and status LED on the box (README, Hardware)
  enabled: false
  chip: gpiochip0
  button_line: 27          # short press: capture the rest pose; long press: start / stop a take
  led_line: 22
  button_active_low: true  # the button pulls the line to ground (pull-up)
  led_active_low: false
  long_press_ms: 1500
  rest_countdown_s: 0      # a short press captures the rest pose after this many seconds

fabric_square_mm: 20          # the suit's checker square at rest (hardware; sim uses sim.square_mm)
fabric_around_squares: 0      # squares once around a sleeve closed on itself (its seam); 0: open
state_dir: /var/lib/skincap   # rest_model.yml, tracker_state.yml: a restart resumes tracking
record_dir: ""                # takes (take format) go below this folder; "": the box cannot record
record_at_start: false        # record a take named BOX_NAME-UTCSTAMP from start to stop (--record)
record_format: png            # take frames: png (1/3 the size; ~80 ms a pair to encode here) or
                              # pgm (0.1 ms; 3.2 MB a pair, 190 MB/s at 60 Hz: needs a fast disk)
health_period_ms: 5000        # health line to the journal and systemd STATUS=
max_frames: 0                 # stop after this many trigger pulses (0: until SIGTERM)
