// SPDX-License-Identifier: Apache-2.0
// For trigger backends on a line (GpiodTrigger, on a real or a sim line): the trigger master's
// pulse train. A thread (SCHED_FIFO when permitted) sleeps to absolute CLOCK_MONOTONIC deadlines
// (clock_nanosleep TIMER_ABSTIME, so errors never accumulate) and drives an OutputLine: the active
// level at each slot, idle again after the active width.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/backend/monotonic.hpp"
#include "skincap/hal/line.hpp"

namespace skincap::hal {

struct PulseSchedule {
    double rate_hz = 60.0;
    int64_t active_ns = 4'000'000;  // time at the active level
    bool active_high = false;       // IMX296 XTR: exposes while low
    uint64_t count = 0;             // 0: until stop()
};

struct PulseStats {
    uint64_t pulses = 0;              // active edges driven
    uint64_t missed_slots = 0;        // slots woken for more than half a period late: skipped
    uint64_t late_edges = 0;          // edges driven later than late_threshold_ns after deadline
    int64_t max_late_ns = 0;          // worst wake-up lateness of any edge
    uint64_t line_errors = 0;         // set() failed
    bool realtime = false;            // the thread runs SCHED_FIFO
    uint64_t realtime_fallbacks = 0;  // starts where SCHED_FIFO was refused (runs SCHED_OTHER)
};

class PulseScheduler {
  public:
    // Called on the pulse thread just before the active edge is driven; must not block.
    using EdgeCallback = std::function<void(uint64_t slot, int64_t t_ns)>;

    // Borrows line: it must outlive the scheduler. rt_priority 0: stay SCHED_OTHER.
    PulseScheduler(OutputLine& line, int rt_priority, int64_t late_threshold_ns);
    ~PulseScheduler();
    PulseScheduler(const PulseScheduler&) = delete;
    PulseScheduler& operator=(const PulseScheduler&) = delete;

    // Slot 0 at first_slot_ns (CLOCK_MONOTONIC). invalid_argument for a width not inside the
    // period; unavailable while running.
    Status start(const PulseSchedule& schedule, int64_t first_slot_ns, EdgeCallback on_edge = {});
    // Returns the line to idle; at most ~20 ms (the sleep chunk) after the call.
    void stop();
    bool running() const { return running_; }
    PulseStats stats() const;

    // The schedule's deadlines: slot k's active edge, and its return to idle.
    int64_t active_deadline_ns(uint64_t slot) const;
    int64_t idle_deadline_ns(uint64_t slot) const { return active_deadline_ns(slot) + active_ns_; }

  private:
    void run();
    bool sleep_until(int64_t t_ns);  // false when stopped meanwhile
    void drive(bool active, int64_t deadline_ns);

    OutputLine& line_;
    int rt_priority_;
    int64_t late_threshold_ns_;
    PulseSchedule schedule_;
    int64_t first_slot_ns_ = 0, active_ns_ = 0, period_ns_ = 0;
    EdgeCallback on_edge_;
    std::atomic<bool> running_{false};
    std::thread thread_;
    mutable std::mutex mu_;  // stats_
    PulseStats stats_;
};

}  // namespace skincap::hal
