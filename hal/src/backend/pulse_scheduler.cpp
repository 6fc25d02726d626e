// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/backend/pulse_scheduler.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <ctime>

namespace skincap::hal {
namespace {

// Sleeps are cut into pieces this long so stop() never waits a whole (slow) period.
constexpr int64_t kChunkNs = 20'000'000;

timespec to_timespec(int64_t t_ns) {
    return timespec{static_cast<time_t>(t_ns / 1'000'000'000),
                    static_cast<long>(t_ns % 1'000'000'000)};
}

}  // namespace

PulseScheduler::PulseScheduler(OutputLine& line, int rt_priority, int64_t late_threshold_ns)
    : line_(line), rt_priority_(rt_priority), late_threshold_ns_(late_threshold_ns) {}

PulseScheduler::~PulseScheduler() {
    stop();
}

Status PulseScheduler::start(const PulseSchedule& schedule, int64_t first_slot_ns,
                             EdgeCallback on_edge) {
    if (running_) {
        return make_error(Errc::unavailable, line_.name() + ": pulses are running");
    }
    if (thread_.joinable()) {
        thread_.join();  // a finite train that ended by itself
    }
    if (!(schedule.rate_hz > 0) || !std::isfinite(schedule.rate_hz)) {
        return make_error(Errc::invalid_argument, line_.name() + ": rate_hz must be > 0");
    }
    const int64_t period_ns = std::llround(1e9 / schedule.rate_hz);
    if (schedule.active_ns <= 0 || schedule.active_ns >= period_ns) {
        return make_error(Errc::invalid_argument,
                          line_.name() + ": the active pulse width (" +
                              std::to_string(schedule.active_ns) +
                              " ns) must be > 0 and shorter than the period (" +
                              std::to_string(period_ns) + " ns)");
    }
    schedule_ = schedule;
    first_slot_ns_ = first_slot_ns;
    active_ns_ = schedule.active_ns;
    period_ns_ = period_ns;
    on_edge_ = std::move(on_edge);
    {
        std::lock_guard lock(mu_);
        const uint64_t fallbacks = stats_.realtime_fallbacks;
        stats_ = PulseStats{};
        stats_.realtime_fallbacks = fallbacks;
    }
    if (auto st = line_.set(!schedule_.active_high); !st) {  // idle before the first slot
        return st;
    }
    running_ = true;
    thread_ = std::thread([this] { run(); });
    return {};
}

void PulseScheduler::stop() {
    running_ = false;
    if (thread_.joinable()) {
        thread_.join();
    }
}

PulseStats PulseScheduler::stats() const {
    std::lock_guard lock(mu_);
    return stats_;
}

int64_t PulseScheduler::active_deadline_ns(uint64_t slot) const {
    // From slot 0 each time, not by adding periods: rounding never accumulates.
    return first_slot_ns_ + std::llround(static_cast<double>(slot) * 1e9 / schedule_.rate_hz);
}

bool PulseScheduler::sleep_until(int64_t t_ns) {
    for (int64_t now = monotonic_ns(); now < t_ns; now = monotonic_ns()) {
        if (!running_) {
            return false;
        }
        // The last piece ends exactly at the deadline (TIMER_ABSTIME): no drift from wake-ups.
        const timespec ts = to_timespec(std::min(t_ns, now + kChunkNs));
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
        }
    }
    return running_;
}

void PulseScheduler::drive(bool active, int64_t deadline_ns) {
    const int64_t late_ns = monotonic_ns() - deadline_ns;
    const bool ok = line_.set(active == schedule_.active_high).ok();
    std::lock_guard lock(mu_);
    stats_.max_late_ns = std::max(stats_.max_late_ns, late_ns);
    stats_.late_edges += late_ns > late_threshold_ns_ ? 1 : 0;
    stats_.line_errors += ok ? 0 : 1;
    stats_.pulses += active && ok ? 1 : 0;
}

void PulseScheduler::run() {
    // SCHED_OTHER sleeps may end up to the timer slack (50 us) late; ask for none.
    (void)prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    bool rt = false;
    if (rt_priority_ > 0) {
        // Needs CAP_SYS_NICE or RLIMIT_RTPRIO (the unit's LimitRTPRIO=); without, run on, counted.
        sched_param p{};
        p.sched_priority = rt_priority_;
        rt = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
    }
    {
        std::lock_guard lock(mu_);
        stats_.realtime = rt;
        stats_.realtime_fallbacks += rt_priority_ > 0 && !rt ? 1 : 0;
    }
    for (uint64_t slot = 0; schedule_.count == 0 || slot < schedule_.count; ++slot) {
        const int64_t on_ns = active_deadline_ns(slot);
        if (!sleep_until(on_ns)) {
            break;
        }
        const int64_t now = monotonic_ns();
        if (now > on_ns + period_ns_ / 2) {
            // Woken far too late (a stalled host): skip the slot rather than pulse off-rate.
            std::lock_guard lock(mu_);
            ++stats_.missed_slots;
            continue;
        }
        if (on_edge_) {
            on_edge_(slot, now);
        }
        drive(true, on_ns);
        const bool go_on = sleep_until(on_ns + active_ns_);
        drive(false, on_ns + active_ns_);  // always back to idle, also when stopped mid-pulse
        if (!go_on) {
            break;
        }
    }
    running_ = false;
}

}  // namespace skincap::hal
