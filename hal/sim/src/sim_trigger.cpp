// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/sim_trigger.hpp"

#include <algorithm>
#include <cmath>

namespace skincap::hal::sim {
namespace {

bool listed(const std::vector<uint64_t>& v, uint64_t k) {
    return std::find(v.begin(), v.end(), k) != v.end();
}

}  // namespace

Result<std::unique_ptr<SimTrigger>> SimTrigger::create(SimLine& line, Clock& clock,
                                                       const SimTriggerConfig& config) {
    const auto& f = config.faults;
    if (config.edge_queue < 1) {
        return make_error(Errc::invalid_argument, config.id + ": edge_queue must be >= 1");
    }
    if (f.jitter_ns < 0 || f.miss_probability < 0 || f.miss_probability > 1 ||
        f.lose_edge_probability < 0 || f.lose_edge_probability > 1) {
        return make_error(Errc::invalid_argument,
                          config.id + ": jitter_ns must be >= 0 and probabilities in [0, 1]");
    }
    return std::unique_ptr<SimTrigger>(new SimTrigger(line, clock, config));
}

SimTrigger::SimTrigger(SimLine& line, Clock& clock, const SimTriggerConfig& config)
    : line_(line), clock_(clock), config_(config), edges_(config.edge_queue) {}

SimTrigger::~SimTrigger() {
    (void)stop_pulses();
}

Status SimTrigger::set_train(const PulseTrain& train, int64_t first_slot_ns) {
    // A finite live train whose last slot has been issued ends by itself: its thread may still be
    // on its way out when the caller has seen the last edge, so it is joined, not refused.
    const bool finishing = running_ && train_.count != 0 && slot_ >= train_.count;
    if (running_ && !finishing) {
        return make_error(Errc::unavailable, config_.id + ": pulses are running");
    }
    if (thread_.joinable()) {
        thread_.join();
    }
    if (!(train.rate_hz > 0) || !std::isfinite(train.rate_hz)) {
        return make_error(Errc::invalid_argument, config_.id + ": rate_hz must be > 0");
    }
    const double period = 1e9 / train.rate_hz;
    if (train.pulse_width_us == 0 || train.pulse_width_us * 1e3 >= period) {
        return make_error(Errc::invalid_argument,
                          config_.id + ": pulse_width_us must be > 0 and shorter than the period");
    }
    if (2.0 * static_cast<double>(config_.faults.jitter_ns) >= period) {
        return make_error(Errc::invalid_argument,
                          config_.id + ": jitter_ns must be below half the period");
    }
    train_ = train;
    period_ns_ = std::llround(period);
    first_slot_ns_ = first_slot_ns;
    slot_ = 0;
    edge_seq_ = 0;
    rng_.seed(config_.faults.seed);  // each start replays the same faults
    live_ = false;
    std::lock_guard lock(mu_);
    edges_.clear();
    armed_ = true;
    return {};
}

Status SimTrigger::arm(const PulseTrain& train, int64_t first_slot_ns) {
    return set_train(train, first_slot_ns);
}

Status SimTrigger::start_pulses(const PulseTrain& train) {
    return start_pulses_at(train, clock_.now_ns());
}

Status SimTrigger::start_pulses_at(const PulseTrain& train, int64_t first_slot_ns) {
    if (auto st = set_train(train, first_slot_ns); !st) {
        return st;
    }
    live_ = true;
    running_ = true;
    thread_ = std::thread([this] { run(); });
    return {};
}

Status SimTrigger::stop_pulses() {
    running_ = false;
    if (thread_.joinable()) {
        thread_.join();
    }
    live_ = false;
    {
        std::lock_guard lock(mu_);
        armed_ = false;
    }
    edge_cv_.notify_all();
    return {};
}

int64_t SimTrigger::slot_ns(uint64_t slot) const {
    return first_slot_ns_ + std::llround(static_cast<double>(slot) * 1e9 / train_.rate_hz);
}

uint64_t SimTrigger::slots() const {
    return slot_;
}

void SimTrigger::run() {
    while (running_ && do_slot()) {
    }
    running_ = false;
}

Status SimTrigger::step() {
    if (live_) {
        return make_error(Errc::unavailable, config_.id + ": live pulses are running");
    }
    return do_slot();
}

Status SimTrigger::do_slot() {
    if (!armed_) {
        return make_error(Errc::unavailable, config_.id + ": not armed");
    }
    if (train_.count != 0 && slot_ >= train_.count) {
        return make_error(Errc::unavailable, config_.id + ": pulse train done");
    }
    const uint64_t slot = slot_++;
    // Draw every random number of the slot whatever happens, so one fault does not shift the rest.
    std::uniform_int_distribution<int64_t> jitter(-config_.faults.jitter_ns,
                                                  config_.faults.jitter_ns);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int64_t rise_ns = slot_ns(slot) + jitter(rng_);
    const bool miss_random = u(rng_) < config_.faults.miss_probability;
    const bool lose_random = u(rng_) < config_.faults.lose_edge_probability;

    // Sleep in short pieces on a live thread, so stop_pulses() never waits long.
    constexpr int64_t kChunkNs = 20'000'000;
    for (int64_t now = clock_.now_ns(); now < rise_ns; now = clock_.now_ns()) {
        if (live_ && !running_) {
            return make_error(Errc::unavailable, config_.id + ": stopped");
        }
        clock_.sleep_until_ns(std::min(rise_ns, now + kChunkNs));
    }

    bool miss = miss_random || listed(config_.faults.miss_slots, slot);
    bool lose = lose_random || listed(config_.faults.lose_edge_slots, slot);
    {
        std::lock_guard lock(mu_);
        if (inject_miss_ > 0) {
            --inject_miss_;
            miss = true;
        }
        if (inject_lose_ > 0) {
            --inject_lose_;
            lose = true;
        }
        // Reached too late (renders slower than the rate): skip rather than burst.
        if (clock_.now_ns() > rise_ns + period_ns_ / 2) {
            miss = true;
        }
        if (miss) {
            ++counters_.missed_slots;
            return {};
        }
        ++counters_.pulses;
        const TriggerEdge edge{edge_seq_++, rise_ns};
        if (lose || !edges_.push(edge)) {
            ++counters_.lost_edges;
        } else {
            ++counters_.edges;
        }
    }
    edge_cv_.notify_one();
    // The edge is queued before the cameras expose, as the edge interrupt precedes the readout.
    line_.fire(rise_ns, static_cast<int64_t>(train_.pulse_width_us) * 1000);
    return {};
}

Result<TriggerEdge> SimTrigger::wait_edge(int64_t timeout_ns) {
    std::unique_lock lock(mu_);
    if (timeout_ns > 0) {  // a poll (0) must not cost a futex call
        edge_cv_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                          [&] { return !edges_.empty() || !armed_; });
    }
    const auto e = edges_.pop();
    if (!e) {
        if (!armed_) {
            return make_error(Errc::unavailable, config_.id + ": not running");
        }
        return make_error(Errc::timeout, config_.id + ": no edge within the timeout");
    }
    return *e;
}

TriggerCounters SimTrigger::counters() const {
    std::lock_guard lock(mu_);
    return counters_;
}

void SimTrigger::miss_next(uint32_t slots) {
    std::lock_guard lock(mu_);
    inject_miss_ += slots;
}

void SimTrigger::lose_next_edges(uint32_t slots) {
    std::lock_guard lock(mu_);
    inject_lose_ += slots;
}

}  // namespace skincap::hal::sim
