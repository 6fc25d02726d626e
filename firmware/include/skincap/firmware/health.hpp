// SPDX-License-Identifier: Apache-2.0
// The daemon's health: one value copied out of the pipeline (Pipeline::health), grouped by the
// stage that counts it. One field table (health_fields) defines every field's summary key, its
// text in the health line (the journal, STATUS=) and whether the control channel's status shows
// it, so the three cannot drift apart.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <variant>

namespace skincap::firmware {

enum class Mode { starting, idle, waiting_rest, tracking, recording, stopped };
// "starting", "idle" (no rest model), "waiting for rest pose", "tracking", "recording" (a take
// runs), "stopped".
const char* mode_name(Mode m);

struct CaptureHealth {
    uint64_t triggers = 0;        // pulses driven (master) or edges seen (slave)
    uint64_t trigger_missed = 0;  // pulse slots the trigger could not drive in time (skipped)
    uint64_t frames_left = 0, frames_right = 0;  // frames the cameras completed
    uint64_t camera_drops = 0;  // frames lost in the cameras (no buffer, device, stalled)
    uint64_t camera_restarts = 0;
    uint64_t paired = 0;
    uint64_t unpaired = 0;       // frames or edges the pairing could not match
    uint64_t pairs_dropped = 0;  // pairs the core was too slow for (queue overflow)
};

struct CoreHealth {
    uint64_t untracked = 0;  // pairs with no rest model to track against, or captured while
                             // the rest pose was learned (queued behind it: stale)
    uint64_t tracked = 0;    // pairs the core reconstructed
    uint64_t track_errors = 0;
    uint32_t vertices = 0;  // of the last mesh
    uint32_t measured = 0;  // of them, measured (state 0 or 1)
    // Tracking lost: for kLostFrames meshes in a row, under a quarter of the lattice measured (an
    // occluder hid the whole suit and the body moved on; the actor left). The LED shows a fault
    // until it is measured again: capture the rest pose again. Episodes: times it began.
    bool lost = false;
    uint64_t lost_episodes = 0;
    static constexpr uint32_t kLostFrames = 30;  // 0.5 s at 60 Hz
    double track_ms_mean = 0;                    // core step per frame [ms], last 1000 frames
    // Trigger edge -> the mesh's last datagram sent [ns]: percentiles over the last 1000 frames,
    // the maximum over all frames.
    int64_t latency_p50_ns = 0, latency_p99_ns = 0, latency_max_ns = 0, latency_mean_ns = 0;
    // Trigger edge -> mid-exposure of the pair (the mesh's capture_ns), mean over the tracked
    // pairs [ns]: a receiver's capture -> receipt latency plus this is trigger -> receipt.
    int64_t trigger_to_capture_ns = 0;
};

struct StreamHealth {
    uint64_t published = 0;  // frames whose every datagram the kernel took
    uint64_t publish_failures = 0;
    uint64_t unstreamed = 0;  // tracked while streaming was off (a take with stream: false)
    std::string destination;
    bool streaming = true;
};

struct RecordHealth {
    uint64_t recorded = 0, record_dropped = 0, record_errors = 0;
};

// The rest model (learned or loaded from state_dir) and the tracker's saved state.
struct RestHealth {
    bool from_state = false;           // the rest model came from state_dir (a restart)
    bool tracking_from_state = false;  // and the tracker resumed from its saved snapshot
    uint32_t vertices = 0;             // 0: no rest model
    double mu_mm = 0, sigma_mm = 0;
    uint64_t attempts = 0, failures = 0;
    uint64_t state_saves = 0, state_save_errors = 0;  // tracker snapshots to state_dir
};

// The published meshes against the board's ground truth (the sim's core::Scorer); zero without.
struct ScoreHealth {
    uint64_t frames = 0;
    double state0_rmse_mm = 0, coverage = 0;
    uint64_t identity_errors = 0;
};

struct Health {
    Mode mode = Mode::starting;
    std::string state;  // mode_name(mode)
    std::string take;   // the running take's name ("": none)
    bool take_record = false, take_stream = false;
    CaptureHealth capture;
    CoreHealth core;
    StreamHealth stream;
    RecordHealth record;
    RestHealth rest;
    ScoreHealth score;
};

using HealthValue = std::variant<uint64_t, double, bool>;

struct HealthField {
    const char* key;  // in the summary (skincapd --summary) and the control channel's status
    HealthValue (*get)(const Health&);
    // Its place in the health line (0: not in it) and the text around its value there (an
    // integer prints as is, a real with 2 decimals).
    int line_rank;
    const char* line_before;
    const char* line_after;
    bool in_status;  // shown in `skincap ctl status`'s health
};

// Every field, in the summary's order.
std::span<const HealthField> health_fields();

// One line for the journal and STATUS=.
std::string health_line(const Health& h);

}  // namespace skincap::firmware
