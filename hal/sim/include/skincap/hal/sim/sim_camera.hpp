// SPDX-License-Identifier: Apache-2.0
// A sim camera in external-trigger mode: it exposes only when its SimLine pulses, rendering its
// view of the SceneSource at mid-exposure into a buffer from its own pool (allocated at
// configure(), recycled when Frames are released; none free = frame dropped and counted).
// Sensor timestamp = rising edge + latency_ns (+ seeded jitter); exposure = pulse width.
// Free-run mode is not supported: there is no sensor timing to run free on.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "skincap/hal/backend/buffer_pool.hpp"
#include "skincap/hal/backend/frame_queue.hpp"
#include "skincap/hal/camera.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/sim/scene_source.hpp"
#include "skincap/hal/sim/sim_line.hpp"

namespace skincap::hal::sim {

// Faults are indexed by trigger: the k-th pulse the camera saw since start() (from 0).
struct SimCameraFaults {
    std::vector<uint64_t> drop_triggers;  // exposed but lost inside the camera (sequence gap)
    double drop_probability = 0.0;
    std::vector<uint64_t> late_triggers;  // delivered late_delay_ns late (after later frames)
    double late_probability = 0.0;
    int64_t late_delay_ns = 0;
    uint64_t stall_at_trigger = std::numeric_limits<uint64_t>::max();  // sensor stops responding
    uint32_t stall_triggers = 0;                                       // ... for this many
    uint64_t seed = 1;
};

struct SimCameraConfig {
    std::string id = "sim";
    int view = 0;                     // 0 left, 1 right: which view of the scene it renders
    int64_t latency_ns = 0;           // trigger edge -> start of exposure (sensor timestamp)
    int64_t timestamp_jitter_ns = 0;  // sensor timestamp noise, uniform +-
    // When a frame is handed over. -1: at its trigger pulse (stepped tests: no wall time passes).
    // >= 0: this long after its exposure ends (the sensor's readout), as a real camera, so
    // latencies measured from the trigger or the exposure include the exposure (the live box).
    int64_t readout_ns = -1;
    int64_t scene_epoch_ns = 0;  // clock time of scene time 0
    SimCameraFaults faults;
};

class SimCamera final : public Camera {
  public:
    // Borrows line, scene and clock: all must outlive the camera.
    static Result<std::unique_ptr<SimCamera>> create(SimLine& line, SceneSource& scene,
                                                     Clock& clock, const SimCameraConfig& config);
    ~SimCamera() override;
    SimCamera(const SimCamera&) = delete;
    SimCamera& operator=(const SimCamera&) = delete;

    const std::string& id() const override { return config_.id; }
    Status configure(const CameraMode& mode) override;
    const CameraMode& mode() const override { return mode_; }
    Status start() override;
    Status stop() override;
    Result<Frame> wait_frame(int64_t timeout_ns) override;
    Status set_controls(uint32_t exposure_us, double gain) override;
    CameraCounters counters() const override;

    // Runtime faults, for the next triggers.
    void drop_next(uint32_t triggers = 1);
    void delay_next(int64_t delay_ns, uint32_t triggers = 1);
    void stall(uint32_t triggers);
    void set_scene_epoch_ns(int64_t epoch_ns);
    // Frames the camera has not handed out: free buffers (for tests of recycling).
    uint32_t free_buffers() const;

  private:
    SimCamera(SimLine& line, SceneSource& scene, Clock& clock, const SimCameraConfig& config);
    void on_pulse(const SimPulse& pulse);
    void release_due(int64_t now_ns);
    void count(uint64_t CameraCounters::*field);
    static bool listed(const std::vector<uint64_t>& v, uint64_t k);

    SimLine& line_;
    SceneSource& scene_;
    Clock& clock_;
    SimCameraConfig config_;
    int token_ = 0;

    mutable std::mutex mu_;  // state below; not held while rendering
    CameraMode mode_;
    bool configured_ = false, running_ = false;
    std::shared_ptr<BufferPool> pool_;
    uint64_t trigger_ = 0, sequence_ = 0;
    std::mt19937_64 rng_;
    uint32_t inject_drop_ = 0, inject_late_ = 0, stall_left_ = 0;
    int64_t inject_late_ns_ = 0;
    struct Delayed {
        int64_t due_ns;
        Frame frame;
    };
    std::vector<Delayed> delayed_;  // capacity buffer_count, reserved at configure

    FrameQueue queue_;
    mutable std::mutex stats_mu_;  // separate, so counters() never waits for a render
    CameraCounters counters_;
};

}  // namespace skincap::hal::sim
