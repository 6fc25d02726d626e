// SPDX-License-Identifier: Apache-2.0
// skincapd's configuration: one YAML file (yaml-cpp), every key documented in
// firmware/skincapd.yml (the shipped default, also the reference). Unknown keys and bad values are
// rejected with the file and the key's full name ("stream.destination"); nothing is guessed.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "skincap/core/base/result.hpp"

namespace skincap::firmware {

enum class Backend { sim, hardware };
enum class TriggerRole {
    master,
    slave
};                                     // master: drive the line; slave: timestamp an external one
enum class RecordFormat { png, pgm };  // take frames: png (small) or pgm (fast)

struct SimSection {
    std::string scenario = "occlusion";  // core::Scenario name
    uint64_t seed = 3;
    double square_mm = 20.0;
    // Frames rendered before the trigger starts (rendering a full-size pair is slower than a
    // frame period on the box's CPU); the cameras then play them forwards and backwards.
    uint32_t prerender_frames = 240;
    // A sim camera hands a frame over this long after its exposure ends (a real sensor's readout
    // and transfer; 0: at the exposure's end), so latencies from the trigger include the exposure.
    uint32_t readout_us = 0;
    // Faults of the simulated devices, for testing the daemon (all off by default).
    struct Faults {
        double drop_probability = 0;  // each camera loses a frame with this probability
        uint32_t stall_left_at = 0;   // the left camera ignores the triggers from this pulse ...
        uint32_t stall_frames = 0;    // ... for this many pulses (0: no stall)
        double jitter_us = 0;         // each trigger edge uniform within +- this of its slot
    } faults;
};

struct CamerasSection {
    std::string left;   // libcamera camera id or model (hardware backend)
    std::string right;  //
    uint32_t width_px = 1456, height_px = 1088;
    uint32_t exposure_us = 4000;  // = trigger pulse (low) width
    double gain = 1.0;
    uint32_t buffers = 12;
    uint32_t timeout_ms = 1000;  // a camera that delivers nothing this long is restarted
    std::string calibration;     // stereo calibration YAML (hardware backend)
};

struct TriggerSection {
    TriggerRole role = TriggerRole::master;
    std::string chip = "gpiochip0";
    uint32_t line = 17;
    double rate_hz = 60.0;
};

struct StreamSection {
    std::string destination = "127.0.0.1:9870";  // ADDR:PORT, unicast or IPv4 multicast
    std::string interface_address;               // multicast: outbound interface
    std::string box_name = "skincap";
    uint32_t keyframe_interval = 60;
};

struct QueueSection {
    uint32_t pairs = 8;    // paired frames waiting for the core (drop-oldest); < buffers
    uint32_t record = 16;  // pairs waiting for the recorder (drop-oldest)
};

struct RestSection {
    // At start, with no rest model in state_dir: learn one from the first pair that shows the
    // fabric (learn), or wait until asked by `skincap ctl rest` or the button (wait).
    bool learn_at_start = true;
    uint32_t attempt_ms = 2000;  // an asked capture tries the pairs of this long, then fails
};

struct TrackingStateSection {
    uint32_t save_period_ms = 1000;  // the tracker's snapshot to state_dir this often (0: never)
    // A snapshot younger than this is resumed at start (a crash and restart); an older one
    // describes a pose the actor has long left, and tracking starts from the rest model.
    uint32_t resume_max_age_s = 10;
};

struct ControlSection {
    std::string key_file;                 // pre-shared key; "": the control port is not opened
    std::string listen = "0.0.0.0:9871";  // ADDR:PORT (TCP)
};

struct PanelSection {
    bool enabled = false;  // hardware: a push button and a status LED on gpio lines
    std::string chip = "gpiochip0";
    uint32_t button_line = 27, led_line = 22;
    bool button_active_low = true;  // pressed pulls the line low (pull-up)
    bool led_active_low = false;
    uint32_t long_press_ms = 1500;  // held this long: start or stop a take
    uint32_t rest_countdown_s = 0;  // a short press captures the rest pose after this countdown
};

struct DaemonConfig {
    std::filesystem::path source;  // the file it came from (for messages)
    Backend backend = Backend::sim;
    SimSection sim;
    CamerasSection cameras;
    TriggerSection trigger;
    StreamSection stream;
    QueueSection queues;
    RestSection rest;
    TrackingStateSection tracking_state;
    ControlSection control;
    PanelSection panel;
    double fabric_square_mm = 20.0;  // the suit's checker square at rest (hardware) [mm]
    // Squares once around a sleeve whose grid closes on itself (its seam); 0: an open fabric.
    int fabric_around_squares = 0;
    std::filesystem::path state_dir = "/var/lib/skincap";  // rest model, tracking state
    std::filesystem::path record_dir;  // takes go below it ("": this box cannot record)
    bool record_at_start = false;      // a take named BOX-UTCSTAMP from start to stop
    RecordFormat record_format = RecordFormat::png;
    uint32_t health_period_ms = 5000;  // health line to the journal and STATUS=
    uint64_t max_frames = 0;           // stop after this many trigger pulses (0: run until SIGTERM)
};

// Parses text (origin names it in messages). Errors: invalid_argument naming origin and key.
Result<DaemonConfig> parse_config(std::string_view yaml, const std::string& origin);
Result<DaemonConfig> load_config(const std::filesystem::path& file);

}  // namespace skincap::firmware
