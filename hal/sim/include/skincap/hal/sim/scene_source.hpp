// SPDX-License-Identifier: Apache-2.0
// What a sim camera sees. Tests use a cheap fake; the simulator adapts core::SuitScene.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

#include "skincap/core/sim/scene.hpp"

namespace skincap::hal::sim {

class SceneSource {
  public:
    virtual ~SceneSource() = default;
    // Renders view 0 (left) or 1 (right) at scene time t_ns (mid-exposure, since the rig's epoch)
    // into out: a CV_8UC1 buffer of the camera's size, to be written in place (reallocating it
    // drops the frame). Runs on the trigger's thread; must be safe to call for both views in turn.
    virtual void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) = 0;
};

// core::SuitScene through SceneSource. SuitScene is immutable and cheap to copy (shared model).
class SuitSceneSource final : public SceneSource {
  public:
    explicit SuitSceneSource(core::SuitScene scene) : scene_(std::move(scene)) {}
    void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) override;
    const core::SuitScene& scene() const { return scene_; }

  private:
    core::SuitScene scene_;
};

}  // namespace skincap::hal::sim
