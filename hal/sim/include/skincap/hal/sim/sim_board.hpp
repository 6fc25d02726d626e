// SPDX-License-Identifier: Apache-2.0
// The simulated box as a Board: the suit scene (core::SuitScene), its frames prerendered
// (PrerenderedSource, with their ground truth), seen by a live SimRig on the wall clock, and every
// mesh the core makes scored against the truth of the frame its pulse showed (core::Scorer).
// SimBoardConfig is also what `skincap sim` builds its stepped rig from (sim_rig_config), so the
// daemon and the tool simulate the same devices.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "skincap/core/sim/scene.hpp"
#include "skincap/core/sim/scoring.hpp"
#include "skincap/hal/board.hpp"
#include "skincap/hal/sim/prerendered_source.hpp"
#include "skincap/hal/sim/sim_rig.hpp"

namespace skincap::hal::sim {

struct SimBoardConfig {
    core::Scenario scenario = core::Scenario::occlusion;
    uint64_t seed = 3;  // the scene's, and every fault's (derived per device)
    double square_mm = 20.0;
    double rate_hz = 60.0;
    uint32_t exposure_us = 4000;
    uint32_t buffers = 12;  // per camera
    uint64_t pulses = 0;    // the pulse train's length (0: until stopped)
    // A frame is handed over this long after its exposure ends (-1: at its pulse, stepped).
    int64_t readout_ns = -1;
    uint32_t prerender_frames = 240;  // SimBoard: frames rendered ahead of time (>= 2)
    struct Faults {
        double drop_probability = 0;  // each camera loses a frame with this probability
        uint32_t drop_every = 0;      // each camera loses every n-th frame (the right half later)
        uint32_t stall_left_at = 0;   // the left camera ignores the triggers from this pulse ...
        uint32_t stall_frames = 0;    // ... for this many pulses (0: no stall)
        uint32_t late_every = 0;      // the right camera delivers every n-th frame 1.5 periods late
        double jitter_us = 0;         // each trigger edge uniform within +- this of its slot
        double miss_probability = 0;  // the trigger misses a pulse with this probability
    } faults;
};

core::SceneConfig sim_scene_config(const SimBoardConfig& config);
// The rig that sees the scene: both cameras in external trigger at the scene's image size, their
// faults seeded from config.seed.
SimRigConfig sim_rig_config(const SimBoardConfig& config, cv::Size image_size);

class SimBoard final : public Board {
  public:
    using Log = std::function<void(const std::string&)>;  // progress lines (start-up takes seconds)
    // Creates the scene and renders config.prerender_frames frames ahead of time.
    static Result<std::unique_ptr<SimBoard>> create(const SimBoardConfig& config,
                                                    const Log& log = {});
    ~SimBoard() override;

    StereoRig& cameras() override { return rig_->cameras(); }
    Trigger& trigger() override { return rig_->trigger(); }
    Clock& clock() override { return clock_; }
    const core::StereoCalibration& calibration() const override { return calib_; }
    const core::FabricInfo& fabric() const override { return fabric_; }
    Status start() override;  // live: the trigger's thread drives the pulses on the wall clock
    Status stop() override;
    bool train_finished() override;
    // Scores the mesh against the truth of the frame pulse trigger_seq showed, computed with the
    // frames ahead of time (live it costs ~7 ms here, and the next pair would wait for it).
    void on_published(const core::MeshFrame& mesh, uint64_t trigger_seq) override;
    std::optional<BoardScore> score() const override;

    SimRig& rig() { return *rig_; }

  private:
    explicit SimBoard(const SimBoardConfig& config);
    SimBoardConfig config_;
    SystemClock clock_;
    std::optional<core::SuitScene> scene_;
    std::unique_ptr<PrerenderedSource> source_;
    std::unique_ptr<SimRig> rig_;  // after the source and the clock it borrows
    core::StereoCalibration calib_;
    core::FabricInfo fabric_;
    core::Scorer scorer_;  // the core thread's (on_published)
    bool scoring_ = false;
    mutable std::mutex score_mu_;  // guards score_
    std::optional<BoardScore> score_;
};

}  // namespace skincap::hal::sim
