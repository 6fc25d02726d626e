// SPDX-License-Identifier: Apache-2.0
// Rest-pose capture (paper 5.1): a request (from the controller's thread, or the one at start
// with rest.at_start: learn) is tried on the core's thread against each pair triggered after its
// countdown, until one shows the fabric or its deadline passes; the asking thread waits for the
// outcome. Its own lock guards the request, the outcome and the rest health.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "skincap/core/track/lattice.hpp"
#include "skincap/core/track/tracker.hpp"
#include "skincap/firmware/config.hpp"
#include "skincap/firmware/health.hpp"
#include "skincap/firmware/pipeline.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/paired_capture.hpp"

namespace skincap::firmware {

class StateStore;

// The kind of a core rest-model error in the technician's terms (RestOutcome::reason).
const char* rest_reason(core::RestFailure kind);

class RestCapture {
  public:
    // Borrows everything: it must outlive this.
    RestCapture(const DaemonConfig& config, hal::Clock& clock, const core::StereoCalibration& calib,
                const core::FabricInfo& fabric, StateStore& store);

    // Any thread: asks for a capture countdown_ns from now and waits for its outcome.
    Result<RestOutcome> request(int64_t countdown_ns);

    // Core thread. At start, with no rest model: learn from the first pair showing the fabric.
    void learn_at_start();
    // A rest model from state_dir is in use.
    void loaded(uint32_t vertices, double mu_mm, double sigma_mm, bool tracking_from_state);
    // One attempt on pair p: a new tracker when learned (p is its frame 0, the rest pose).
    std::unique_ptr<core::Tracker> try_pair(const hal::StereoFrame& p);
    // No pair came: an asked capture still ends at its deadline.
    void check_deadline(int64_t now_ns);
    // The capture ended: a capture under way fails ("stopped").
    void stopped();

    bool active() const;  // a capture is under way (Mode::waiting_rest)
    RestHealth health() const;

  private:
    // A capture in progress. id 0: the one at start, which tries until a pair shows the fabric.
    struct Request {
        bool active = false;
        uint64_t id = 0;
        int64_t not_before_ns = 0;        // pairs triggered earlier are not used [ns, clock]
        int64_t deadline_ns = INT64_MAX;  // fails when nothing was learned by then
        uint64_t tries = 0;
        std::string last_error;
        core::RestFailure last_failure = core::RestFailure::unknown;
    };
    void finish(uint64_t id, RestOutcome o);

    const DaemonConfig& cfg_;
    hal::Clock& clock_;
    const core::StereoCalibration& calib_;
    const core::FabricInfo& fabric_;
    StateStore& store_;
    mutable std::mutex mu_;  // guards everything below
    std::condition_variable cv_;
    Request req_;
    uint64_t next_id_ = 1, done_id_ = 0;
    RestOutcome done_;
    RestHealth h_;  // its state_saves are the store's
};

}  // namespace skincap::firmware
