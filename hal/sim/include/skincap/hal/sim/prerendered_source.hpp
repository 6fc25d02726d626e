// SPDX-License-Identifier: Apache-2.0
// A SceneSource that renders a scene's frames ahead of time and then serves copies of them, for
// the live (wall-clock) simulated box: a full-size pair takes longer to render than a 60 Hz frame
// period here, a copy does not. Frame k of the trigger shows prerendered frame pingpong(k): 0, 1,
// ..., n-1, n-2, ..., 1, 0, 1, ... so that the motion never jumps (the tracker sees a scene that
// plays forwards and backwards).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/ground_truth.hpp"
#include "skincap/core/sim/scene.hpp"
#include "skincap/hal/sim/scene_source.hpp"

namespace skincap::hal::sim {

class PrerenderedSource final : public SceneSource {
  public:
    // Renders n >= 2 pairs at mid-exposure times k / rate_hz + exposure_us / 2, and the scene's
    // ground truth at each (a scorer looks it up per frame: computing it live costs a frame
    // period). progress(k, n) is called after each pair (start-up takes seconds).
    PrerenderedSource(const core::SuitScene& scene, uint32_t n, double rate_hz,
                      uint32_t exposure_us,
                      const std::function<void(uint32_t, uint32_t)>& progress = {});

    void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) override;

    uint32_t size() const { return uint32_t(frames_[0].size()); }
    // Which prerendered frame trigger pulse k shows, and that frame's scene time [ns].
    uint32_t frame_of(uint64_t pulse_index) const;
    int64_t scene_time_ns(uint64_t pulse_index) const { return times_ns_[frame_of(pulse_index)]; }
    // The ground truth of the frame trigger pulse k shows (SuitScene::ground_truth at its time).
    const std::vector<core::GroundTruthCorner>& ground_truth(uint64_t pulse_index) const {
        return truth_[frame_of(pulse_index)];
    }

  private:
    std::vector<cv::Mat> frames_[2];
    std::vector<int64_t> times_ns_;
    std::vector<std::vector<core::GroundTruthCorner>> truth_;
};

}  // namespace skincap::hal::sim
