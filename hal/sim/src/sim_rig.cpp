// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/sim_rig.hpp"

namespace skincap::hal::sim {

Result<std::unique_ptr<SimRig>> SimRig::create(const SimRigConfig& config, SceneSource& scene,
                                               Clock& clock) {
    std::unique_ptr<SimRig> rig(new SimRig(config, clock));
    auto trigger = SimTrigger::create(rig->line_, clock, config.trigger);
    if (!trigger) {
        return trigger.error();
    }
    rig->trigger_ = std::move(*trigger);

    std::unique_ptr<Camera> cams[2];
    const SimCameraConfig* cfgs[2] = {&config.left, &config.right};
    for (int v = 0; v < 2; ++v) {
        SimCameraConfig c = *cfgs[v];
        c.view = v;
        auto cam = SimCamera::create(rig->line_, scene, clock, c);
        if (!cam) {
            return cam.error();
        }
        rig->sim_cams_[v] = cam->get();
        cams[v] = std::move(*cam);
    }
    auto stereo = StereoRig::create(std::move(cams[0]), std::move(cams[1]));
    if (!stereo) {
        return stereo.error();
    }
    rig->rig_ = std::move(*stereo);
    if (auto st = rig->rig_->configure(config.mode); !st) {
        return st.error();
    }
    return rig;
}

SimRig::SimRig(const SimRigConfig& config, Clock& clock) : config_(config), clock_(clock) {}

SimRig::~SimRig() {
    (void)stop();
}

Status SimRig::start(RunMode mode) {
    // Slot 0 and scene time 0 coincide, so scene time = clock time - epoch for every frame.
    epoch_ns_ = clock_.now_ns();
    for (auto* cam : sim_cams_) {
        cam->set_scene_epoch_ns(epoch_ns_);
    }
    if (auto st = rig_->start(); !st) {
        return st;
    }
    Status st = mode == RunMode::live ? trigger_->start_pulses_at(config_.train, epoch_ns_)
                                      : trigger_->arm(config_.train, epoch_ns_);
    if (!st) {
        (void)rig_->stop();
    }
    return st;
}

Status SimRig::step() {
    return trigger_->step();
}

Status SimRig::stop() {
    Status t = trigger_ ? trigger_->stop_pulses() : Status{};
    Status c = rig_ ? rig_->stop() : Status{};
    return t ? c : t;
}

}  // namespace skincap::hal::sim
