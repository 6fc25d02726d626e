// SPDX-License-Identifier: Apache-2.0
// The capture loop's core, shared by the box, `skincap sim` and the benchmark: takes trigger
// edges and both cameras' frames as they come and pairs them (core::FramePairer). Backend-neutral:
// with sim backends it is the code that ships.
#pragma once

#include <memory>
#include <optional>

#include "skincap/core/capture/frame_pairing.hpp"
#include "skincap/hal/frame.hpp"
#include "skincap/hal/stereo_rig.hpp"
#include "skincap/hal/trigger.hpp"

namespace skincap::hal {

using StereoFrame = core::FramePair<Frame>;

// The IMX296's delay from the trigger edge to its frame's sensor timestamp [ns] (measured); the sim
// cameras use it too.
constexpr int64_t kTriggerToTimestampNs = 150'000;

// The pairing of a live capture at rate_hz. Immediate (the box): a complete pair goes out at once,
// without waiting an edge to settle (that would cost a frame period of latency), and few edges
// stay pending: undecided edges hold the other camera's frames and so its buffers, and while one
// camera stalls a deep pending list would starve the other (pairs queued + pending < buffers).
// Settled (`skincap sim`, whose faults include frames that arrive after the next edge): each edge
// waits for the next before it is decided.
enum class PairingMode { immediate, settled };
core::PairingConfig live_pairing_config(double rate_hz, PairingMode mode);

class PairedCapture {
  public:
    // Borrows rig and trigger (a trigger that can report edges).
    static Result<std::unique_ptr<PairedCapture>> create(StereoRig& rig, Trigger& trigger,
                                                         const core::PairingConfig& config);

    // Waits up to timeout_ns for a trigger edge, then moves every edge and frame available into
    // the pairer. Errors only for what the loop cannot go on with (e.g. not_supported edges);
    // a stopped source is simply empty.
    Status poll(int64_t timeout_ns);
    std::optional<StereoFrame> pop_pair() { return pairer_.pop_pair(); }
    // End of stream: decides every pending edge.
    void flush() { pairer_.flush(); }
    const core::PairingCounters& counters() const { return pairer_.counters(); }

  private:
    PairedCapture(StereoRig& rig, Trigger& trigger, core::FramePairer<Frame> pairer)
        : rig_(rig), trigger_(trigger), pairer_(std::move(pairer)) {}
    Status take_edge(Result<TriggerEdge> e, bool& got);

    StereoRig& rig_;
    Trigger& trigger_;
    core::FramePairer<Frame> pairer_;
};

}  // namespace skincap::hal
