// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/backend/line_trigger.hpp"

#include <chrono>

namespace skincap::hal {
namespace {

constexpr int64_t kMonitorWaitNs = 50'000'000;  // how soon the monitor sees the destructor

}  // namespace

Result<std::unique_ptr<LineTrigger>> LineTrigger::create(const LineTriggerConfig& config,
                                                         std::unique_ptr<OutputLine> output,
                                                         std::unique_ptr<InputLine> input) {
    if (auto st = check(config, output.get(), input.get()); !st) {
        return st.error();
    }
    return std::unique_ptr<LineTrigger>(
        new LineTrigger(config, std::move(output), std::move(input)));
}

Status LineTrigger::check(const LineTriggerConfig& config, const OutputLine* output,
                          const InputLine* input) {
    if (output == nullptr && input == nullptr) {
        return make_error(Errc::invalid_argument, config.id + ": no output and no input line");
    }
    if (config.edge_queue < 1 || config.exposure_offset_ns < 0 || config.rt_priority < 0 ||
        config.rt_priority > 99) {
        return make_error(Errc::invalid_argument,
                          config.id +
                              ": edge_queue >= 1, exposure_offset_ns >= 0 and "
                              "rt_priority in [0, 99] required");
    }
    return {};
}

LineTrigger::LineTrigger(const LineTriggerConfig& config, std::unique_ptr<OutputLine> output,
                         std::unique_ptr<InputLine> input)
    : config_(config),
      output_(std::move(output)),
      input_(std::move(input)),
      edges_(config.edge_queue) {
    if (output_) {
        scheduler_ = std::make_unique<PulseScheduler>(*output_, config_.rt_priority,
                                                      config_.late_threshold_ns);
    }
    if (input_) {
        reporting_ = true;
        monitoring_ = true;
        monitor_ = std::thread([this] { monitor(); });
    }
}

LineTrigger::~LineTrigger() {
    if (scheduler_) {
        scheduler_->stop();
    }
    monitoring_ = false;
    if (monitor_.joinable()) {
        monitor_.join();
    }
}

Status LineTrigger::start_pulses(const PulseTrain& train) {
    const int64_t period_ns = train.rate_hz > 0 ? static_cast<int64_t>(1e9 / train.rate_hz) : 0;
    return start_pulses_at(train, monotonic_ns() + period_ns);
}

Status LineTrigger::start_pulses_at(const PulseTrain& train, int64_t first_slot_ns) {
    if (!scheduler_) {
        return make_error(Errc::not_supported, config_.id + ": no output line (slave)");
    }
    PulseSchedule s;
    s.rate_hz = train.rate_hz;
    s.active_ns = int64_t{train.pulse_width_us} * 1000 - config_.exposure_offset_ns;
    s.active_high = !config_.active_low;
    s.count = train.count;
    PulseScheduler::EdgeCallback cb;
    if (!input_) {
        // No input wired back: the edges are the ones driven, stamped on the pulse thread.
        cb = [this](uint64_t, int64_t t_ns) { push_edge(t_ns); };
        std::lock_guard lock(mu_);
        edges_.clear();
        edge_seq_ = 0;
        reporting_ = true;
    }
    auto st = scheduler_->start(s, first_slot_ns, std::move(cb));
    if (!st) {
        if (!input_) {
            std::lock_guard lock(mu_);
            reporting_ = false;
        }
        return make_error(st.error().code, config_.id + ": " + st.error().message);
    }
    return {};
}

Status LineTrigger::stop_pulses() {
    if (!scheduler_) {
        return make_error(Errc::not_supported, config_.id + ": no output line (slave)");
    }
    scheduler_->stop();
    if (!input_) {
        {
            std::lock_guard lock(mu_);
            reporting_ = false;
        }
        edge_cv_.notify_all();
    }
    return {};
}

void LineTrigger::push_edge(int64_t t_ns) {
    {
        std::lock_guard lock(mu_);
        const TriggerEdge edge{edge_seq_++, t_ns};
        if (!edges_.push(edge)) {
            ++counters_.lost_edges;
            return;
        }
        ++counters_.edges;
    }
    edge_cv_.notify_one();
}

void LineTrigger::monitor() {
    while (monitoring_) {
        auto e = input_->wait_event(kMonitorWaitNs);
        if (e) {
            push_edge(e->timestamp_ns);
        } else if (e.error().code != Errc::timeout) {
            std::lock_guard lock(mu_);
            ++counters_.lost_edges;  // a read error: the edge, if any, is gone
        }
    }
}

Result<TriggerEdge> LineTrigger::wait_edge(int64_t timeout_ns) {
    std::unique_lock lock(mu_);
    if (timeout_ns > 0) {  // a poll (0) must not cost a futex call
        edge_cv_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                          [&] { return !edges_.empty() || !reporting_; });
    }
    const auto e = edges_.pop();
    if (!e) {
        if (!reporting_) {
            return make_error(Errc::unavailable, config_.id + ": not running");
        }
        return make_error(Errc::timeout, config_.id + ": no edge within the timeout");
    }
    return *e;
}

TriggerCounters LineTrigger::counters() const {
    TriggerCounters c;
    {
        std::lock_guard lock(mu_);
        c = counters_;
    }
    if (scheduler_) {
        const PulseStats s = scheduler_->stats();
        c.pulses = s.pulses;
        c.missed_slots = s.missed_slots;
    }
    return c;
}

PulseStats LineTrigger::pulse_stats() const {
    return scheduler_ ? scheduler_->stats() : PulseStats{};
}

}  // namespace skincap::hal
