// SPDX-License-Identifier: Apache-2.0
// The state store: state_dir's rest model (rest_model.yml, written when one is learned) and the
// tracker's snapshot (tracker_state.yml, every tracking_state.save_period_ms on its own thread
// at idle priority, and at stop), and resuming from both at start. Its own lock guards only its
// counters.
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/tracker.hpp"
#include "skincap/firmware/bounded_queue.hpp"
#include "skincap/firmware/config.hpp"

namespace skincap::firmware {

// Lowers the calling thread to the CPU capture and core leave (SCHED_IDLE, else nice 10).
void lower_priority(const char* who);

class StateStore {
  public:
    // started_at: when the daemon started; a snapshot's age is taken then.
    StateStore(const DaemonConfig& config, std::filesystem::file_time_type started_at);
    ~StateStore();

    Status open();  // creates state_dir
    void start();   // the writer thread
    void join();    // after close(): once the last snapshot is written

    struct Resumed {
        std::unique_ptr<core::Tracker> tracker;
        uint64_t next_index = 0;  // the frame index the tracker goes on with
        bool from_snapshot = false;
        uint32_t vertices = 0;
        double mu_mm = 0, sigma_mm = 0;
    };
    // Core thread, at start: the rest model and, if young enough, the tracker's snapshot.
    std::optional<Resumed> resume(const core::StereoCalibration& calib) const;
    // Core thread: saves a learned rest model (the old snapshot describes the old one: removed).
    // Returns the file; a failure is logged (tracking goes on from the model in memory).
    std::filesystem::path save_rest(const core::RestModel& rest);
    // Core thread: a snapshot for the writer when one is due at now_ns (the newest wins).
    void maybe_save(int64_t now_ns, const core::Tracker& tracker);
    // Core thread, at its end: the last state, for a restart that comes soon; no more after.
    void close(const core::Tracker* tracker);

    uint64_t saves() const;
    uint64_t save_errors() const;

  private:
    void run();
    const DaemonConfig& cfg_;
    const std::filesystem::file_time_type started_at_;
    const int64_t save_period_ns_;
    int64_t next_save_ns_ = 0;  // core thread's
    BoundedQueue<core::TrackerSnapshot> snapshots_{1};
    std::thread thread_;
    mutable std::mutex mu_;  // guards the counters
    uint64_t saves_ = 0, errors_ = 0;
};

}  // namespace skincap::firmware
