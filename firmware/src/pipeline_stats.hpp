// SPDX-License-Identifier: Apache-2.0
// The capture and core threads' counters: pairs, pairing faults, tracking, publishing and the
// latency windows, with the stream's destination. Its own lock guards all of it (never held while
// calling out).
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "skincap/core/capture/frame_pairing.hpp"
#include "skincap/firmware/health.hpp"

namespace skincap::firmware {

class PipelineStats {
  public:
    // Capture thread.
    void paired(bool dropped);
    void set_pairing(const core::PairingCounters& c);  // the pairer's, copied after each poll

    // Core thread.
    void untracked();
    void track_error();
    struct Tracked {
        int64_t step_ns = 0;     // the core's step
        int64_t latency_ns = 0;  // trigger edge -> sent
        int64_t capture_after_trigger_ns = 0;
        bool streamed = false, sent = false;
        uint32_t vertices = 0;
        uint32_t measured = 0;  // vertices in state 0 or 1
    };
    void tracked(const Tracked& t);
    // For the stream's metadata: pairs the core dropped, frames the pairing could not match.
    void drops(uint64_t& pairs_dropped, uint64_t& unpaired) const;

    void set_destination(const std::string& destination);

    // Fills capture (paired, unpaired, pairs_dropped), core and stream (not streaming).
    void fill(Health& h) const;

  private:
    static constexpr size_t kWindow = 1000;  // latency / step-time samples kept
    mutable std::mutex mu_;
    CaptureHealth capture_;
    CoreHealth core_;
    StreamHealth stream_;
    core::PairingCounters pairing_;
    std::vector<int64_t> latency_ns_, step_ns_;
    size_t sample_next_ = 0;
    double capture_after_trigger_sum_ns_ = 0;  // over the tracked pairs
    uint32_t low_run_ = 0;  // meshes in a row with under a quarter of the lattice measured
};

}  // namespace skincap::firmware
