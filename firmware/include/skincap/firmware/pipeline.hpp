// skincapd's pipeline: trigger -> cameras -> pairing (capture thread) -> core (its own thread:
// rest model, tracking, publishing over UDP) -> recorder (its own thread, optional). Stages are
// joined by BoundedQueues that drop their oldest item when full, so a slow stage never stalls
// capture; every drop and fault is a counter in Health, published in the stream's metadata.
// The same code runs with the sim backends (PrerenderedSource on the wall clock) and on the box.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "skincap/core/result.hpp"
#include "skincap/firmware/config.hpp"

namespace skincap::firmware {

struct Health {
    uint64_t triggers = 0;        // pulses driven (master) or edges seen (slave)
    uint64_t trigger_missed = 0;  // pulse slots the trigger could not drive in time (skipped)
    uint64_t frames_left = 0, frames_right = 0;  // frames the cameras completed
    uint64_t camera_drops = 0;  // frames lost in the cameras (no buffer, device, stalled)
    uint64_t camera_restarts = 0;
    uint64_t paired = 0;
    uint64_t unpaired = 0;       // frames or edges the pairing could not match
    uint64_t pairs_dropped = 0;  // pairs the core was too slow for (queue overflow)
    uint64_t tracked = 0;        // pairs the core reconstructed
    uint64_t track_errors = 0;
    uint64_t published = 0;  // frames whose every datagram the kernel took
    uint64_t publish_failures = 0;
    uint64_t recorded = 0, record_dropped = 0, record_errors = 0;
    // Trigger edge -> the mesh's last datagram sent [ns]: percentiles over the last 1000 frames
    // after the first second (steady state), the maximum over all frames.
    int64_t latency_p50_ns = 0, latency_p99_ns = 0, latency_max_ns = 0;
    double track_ms_mean = 0;      // core step per frame [ms], last 1000 frames
    bool rest_from_state = false;  // the rest model came from state_dir (a restart)
    // Sim backend: the published meshes against the scene's ground truth (core::Scorer).
    uint64_t scored_frames = 0;
    double state0_rmse_mm = 0, coverage = 0;
    uint64_t identity_errors = 0;
    uint32_t vertices = 0;
    std::string state;  // "starting", "waiting for rest pose", "tracking", "stopped"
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

  private:
    struct Impl;
    explicit Pipeline(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// One line for the journal and STATUS=.
std::string health_line(const Health& h);

}  // namespace skincap::firmware
