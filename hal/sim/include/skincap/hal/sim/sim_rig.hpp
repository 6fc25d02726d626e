// SPDX-License-Identifier: Apache-2.0
// The whole simulated rig: one SimLine, a SimTrigger driving it and two SimCameras (views 0 and 1)
// listening to it, owned as a StereoRig. Everything above it (pairing, writing) is the code the box
// runs with real backends.
#pragma once

#include <memory>

#include "skincap/hal/clock.hpp"
#include "skincap/hal/sim/scene_source.hpp"
#include "skincap/hal/sim/sim_camera.hpp"
#include "skincap/hal/sim/sim_line.hpp"
#include "skincap/hal/sim/sim_trigger.hpp"
#include "skincap/hal/stereo_rig.hpp"

namespace skincap::hal::sim {

inline SimCameraConfig named_camera(const char* id, int view) {
    SimCameraConfig c;
    c.id = id;
    c.view = view;
    return c;
}

struct SimRigConfig {
    CameraMode mode;  // both cameras (external trigger)
    PulseTrain train;
    SimTriggerConfig trigger;
    SimCameraConfig left = named_camera("sim-left", 0);  // view is set by the rig
    SimCameraConfig right = named_camera("sim-right", 1);
};

enum class RunMode {
    stepped,  // step() drives one pulse on the caller's thread: deterministic
    live,     // the trigger's thread drives pulses on the Clock
};

class SimRig {
  public:
    // Borrows scene and clock: both must outlive the rig.
    static Result<std::unique_ptr<SimRig>> create(const SimRigConfig& config, SceneSource& scene,
                                                  Clock& clock);
    ~SimRig();
    SimRig(const SimRig&) = delete;
    SimRig& operator=(const SimRig&) = delete;

    // Configures and starts both cameras, then the trigger: slot 0 and scene time 0 are now.
    Status start(RunMode mode);
    Status step();  // stepped mode
    Status stop();

    StereoRig& cameras() { return *rig_; }
    SimCamera& camera(int view) { return *sim_cams_[view == 0 ? 0 : 1]; }
    SimTrigger& trigger() { return *trigger_; }
    SimLine& line() { return line_; }
    Clock& clock() { return clock_; }
    const SimRigConfig& config() const { return config_; }
    int64_t scene_epoch_ns() const { return epoch_ns_; }

  private:
    SimRig(const SimRigConfig& config, Clock& clock);
    SimRigConfig config_;
    Clock& clock_;
    SimLine line_;  // declared first: destroyed after everything that listens to or drives it
    std::unique_ptr<SimTrigger> trigger_;
    std::unique_ptr<StereoRig> rig_;
    SimCamera* sim_cams_[2] = {nullptr, nullptr};  // the rig's cameras, borrowed for faults
    int64_t epoch_ns_ = 0;
};

}  // namespace skincap::hal::sim
