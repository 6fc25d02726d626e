// skincapd's pipeline: trigger -> cameras -> pairing (capture thread) -> core (its own thread:
// rest model, tracking, publishing over UDP) -> recorder (its own thread, optional). Stages are
// joined by BoundedQueues that drop their oldest item when full, so a slow stage never stalls
// capture; every drop and fault is a counter in Health, published in the stream's metadata.
// The same code runs with the sim backends (PrerenderedSource on the wall clock) and on the box.
//
// Operating it (the control channel and the panel call these from their own threads): a rest pose
// is learned on request (or from the first pair, rest.at_start: learn) and replaces the old one;
// a take records the raw pairs below record_dir and/or streams; the stream's destination can be
// changed while running. The tracker's state is saved to state_dir every
// tracking_state.save_period_ms, so a restart goes on tracking where the last run stopped.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "skincap/core/base/result.hpp"
#include "skincap/firmware/config.hpp"

namespace skincap::firmware {

enum class Mode { starting, idle, waiting_rest, tracking, recording, stopped };
// "starting", "idle" (no rest model), "waiting for rest pose", "tracking", "recording" (a take
// runs), "stopped".
const char* mode_name(Mode m);

struct Health {
    uint64_t triggers = 0;        // pulses driven (master) or edges seen (slave)
    uint64_t trigger_missed = 0;  // pulse slots the trigger could not drive in time (skipped)
    uint64_t frames_left = 0, frames_right = 0;  // frames the cameras completed
    uint64_t camera_drops = 0;  // frames lost in the cameras (no buffer, device, stalled)
    uint64_t camera_restarts = 0;
    uint64_t paired = 0;
    uint64_t unpaired = 0;       // frames or edges the pairing could not match
    uint64_t pairs_dropped = 0;  // pairs the core was too slow for (queue overflow)
    uint64_t untracked = 0;      // pairs with no rest model to track against, or captured while
                                 // the rest pose was learned (queued behind it: stale)
    uint64_t tracked = 0;        // pairs the core reconstructed
    uint64_t track_errors = 0;
    uint64_t published = 0;  // frames whose every datagram the kernel took
    uint64_t publish_failures = 0;
    uint64_t unstreamed = 0;  // tracked while streaming was off (a take with stream: false)
    uint64_t state_saves = 0, state_save_errors = 0;  // tracker snapshots to state_dir
    uint64_t recorded = 0, record_dropped = 0, record_errors = 0;
    // Trigger edge -> the mesh's last datagram sent [ns]: percentiles over the last 1000 frames,
    // the maximum over all frames.
    int64_t latency_p50_ns = 0, latency_p99_ns = 0, latency_max_ns = 0, latency_mean_ns = 0;
    // Trigger edge -> mid-exposure of the pair (the mesh's capture_ns), mean over the tracked
    // pairs [ns]: a receiver's capture -> receipt latency plus this is trigger -> receipt.
    int64_t trigger_to_capture_ns = 0;
    double track_ms_mean = 0;          // core step per frame [ms], last 1000 frames
    bool rest_from_state = false;      // the rest model came from state_dir (a restart)
    bool tracking_from_state = false;  // and the tracker resumed from its saved snapshot
    uint32_t rest_vertices = 0;        // 0: no rest model
    double rest_mu_mm = 0, rest_sigma_mm = 0;
    uint64_t rest_attempts = 0, rest_failures = 0;
    // Sim backend: the published meshes against the scene's ground truth (core::Scorer).
    uint64_t scored_frames = 0;
    double state0_rmse_mm = 0, coverage = 0;
    uint64_t identity_errors = 0;
    uint32_t vertices = 0;
    Mode mode = Mode::starting;
    std::string state;  // mode_name(mode)
    std::string take;   // the running take's name ("": none)
    bool take_record = false, take_stream = false;
    std::string stream_destination;
    bool streaming = true;
};

// The outcome of a rest pose capture (capture_rest).
struct RestOutcome {
    bool ok = false;
    // Failed: "no fabric seen", "too few corners", "stereo registration ambiguous",
    // "stereo registration failed", "no frames" (nothing captured in the attempt), "stopped".
    std::string reason;
    std::string message;                        // the core's words
    uint32_t vertices = 0, rows = 0, cols = 0;  // the lattice learned, its grid's extent
    double mu_mm = 0, sigma_mm = 0;
};

class Pipeline {
  public:
    // Builds the backends the configuration names (sim: renders the prerendered frames now,
    // logging progress). Errors name what is missing (a camera, the gpio chip, the state dir).
    static Result<std::unique_ptr<Pipeline>> create(const DaemonConfig& config);
    ~Pipeline();
    Pipeline(const Pipeline&) = delete;
    Pipeline& operator=(const Pipeline&) = delete;

    Status start();  // starts the threads, then the cameras and the trigger
    // Stops the trigger and cameras, drains the queues and joins every thread. Idempotent.
    Status stop();
    // True once the capture has ended by itself (max_frames reached, or a fatal device error).
    bool finished() const;
    Health health() const;
    // A first mesh frame was published since start().
    bool tracking() const;

    // Learns a new rest pose from the first pair captured countdown_ns from now that shows the
    // fabric, trying pairs for rest.attempt_ms; blocks until then. The new model is saved and
    // tracking restarts from it. Refused (Errc::unavailable, saying why) while a take runs or
    // another capture is under way.
    Result<RestOutcome> capture_rest(int64_t countdown_ns);
    // Starts take NAME: raw pairs recorded to record_dir/NAME (record) and/or meshes streamed
    // (stream; streaming is on between takes). The same take again is accepted (idempotent);
    // another running, an existing folder, or record without record_dir are refused.
    Status start_take(const std::string& name, bool record, bool stream);
    // Ends the take once the recorder has written what it holds. No take running: accepted.
    Status stop_take();
    // Streams to ADDR:PORT from the next frame (the old socket is closed). Errors name the
    // destination.
    Status set_stream_destination(const std::string& destination);

  private:
    struct Impl;
    explicit Pipeline(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// One line for the journal and STATUS=.
std::string health_line(const Health& h);

}  // namespace skincap::firmware
