// SPDX-License-Identifier: Apache-2.0
// Board: what one box is made of, as the daemon sees it: the two cameras, the trigger, the clock
// they stamp with, the rig's calibration and the suit's fabric, and the pulse train the trigger
// drives. A backend builds one (hal/sim's SimBoard, hal/device's DeviceBoard) and hands it over;
// the code above it never asks which one it has. Optional hooks do nothing by default: the sim
// board uses them to score the meshes against its ground truth.
#pragma once

#include <cstdint>
#include <optional>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/stereo_rig.hpp"
#include "skincap/hal/trigger.hpp"

namespace skincap::hal {

// The published meshes against a ground truth (a sim board's core::Scorer), for health.
struct BoardScore {
    uint64_t frames = 0;        // meshes scored
    double state0_rmse_mm = 0;  // position error of the corners reported in state 0 [mm]
    double coverage = 0;        // visible known corners reported in state 0: fraction
    uint64_t identity_errors = 0;
};

class Board {
  public:
    virtual ~Board() = default;

    // The parts, owned by the board (borrowed for its lifetime). cameras(), trigger() and clock()
    // are safe to call from any thread; their counters are the backends' (thread-safe).
    virtual StereoRig& cameras() = 0;
    virtual Trigger& trigger() = 0;
    virtual Clock& clock() = 0;
    virtual const core::StereoCalibration& calibration() const = 0;
    virtual const core::FabricInfo& fabric() const = 0;

    // Starts the cameras, then the trigger's pulse train (an external-trigger camera waits for
    // its first edge). stop() stops the trigger (if still running) and the cameras.
    virtual Status start() = 0;
    virtual Status stop() = 0;
    // A finite pulse train (count > 0) has been driven in full: no more edges will come.
    virtual bool train_finished() = 0;

    // Hook: the core made this mesh from the pair of trigger pulse trigger_seq (called on the
    // core's thread after the send, whether or not it was streamed).
    virtual void on_published(const core::MeshFrame& mesh, uint64_t trigger_seq) {
        (void)mesh;
        (void)trigger_seq;
    }
    // The meshes scored so far (any thread); none on a board without a ground truth.
    virtual std::optional<BoardScore> score() const { return std::nullopt; }
};

}  // namespace skincap::hal
