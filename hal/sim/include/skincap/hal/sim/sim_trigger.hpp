// SPDX-License-Identifier: Apache-2.0
// The sim trigger master: a pulse train on a SimLine at rate_hz, with seeded jitter and injectable
// missed pulses and lost edges. It also monitors its own line (wait_edge), like the box's gpiod
// input wired to the trigger output.
//
// Two ways to run it:
//   live     start_pulses(): a thread sleeps on the Clock until each slot (real time on a
//            SystemClock); cameras render on that thread. A slot it reaches more than half a
//            period late is skipped and counted (missed_slots), as a pulse generator that cannot
//            keep up.
//   stepped  arm() then step(): each step drives the next slot on the caller's thread, after
//            sleeping on the Clock (a jump on a SimClock). Deterministic: tests and `skincap sim`.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "skincap/hal/backend/edge_ring.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/sim/sim_line.hpp"
#include "skincap/hal/trigger.hpp"

namespace skincap::hal::sim {

struct SimTriggerFaults {
    int64_t jitter_ns = 0;  // each rise uniform within +-jitter_ns of its slot (< period / 2)
    std::vector<uint64_t> miss_slots;  // slots (from 0 at start) not driven: no pulse, no edge
    double miss_probability = 0.0;
    std::vector<uint64_t> lose_edge_slots;  // pulse driven (cameras fire) but its edge not reported
    double lose_edge_probability = 0.0;
    uint64_t seed = 1;
};

struct SimTriggerConfig {
    std::string id = "sim-trigger";
    SimTriggerFaults faults;
    size_t edge_queue = 256;  // edges not yet taken; more are lost and counted
};

class SimTrigger final : public Trigger {
  public:
    // Borrows line and clock: both must outlive the trigger.
    static Result<std::unique_ptr<SimTrigger>> create(SimLine& line, Clock& clock,
                                                      const SimTriggerConfig& config);
    ~SimTrigger() override;
    SimTrigger(const SimTrigger&) = delete;
    SimTrigger& operator=(const SimTrigger&) = delete;

    const std::string& id() const override { return config_.id; }
    // Live: slot 0 at now (or at first_slot_ns). Restarting resets slots and edge sequence.
    Status start_pulses(const PulseTrain& train) override;
    Status start_pulses_at(const PulseTrain& train, int64_t first_slot_ns);
    Status stop_pulses() override;
    Result<TriggerEdge> wait_edge(int64_t timeout_ns) override;
    TriggerCounters counters() const override;

    // Stepped: sets the train with slot 0 at first_slot_ns, without a thread.
    Status arm(const PulseTrain& train, int64_t first_slot_ns);
    // Drives the next slot (or skips it, if faulted). unavailable when not armed, when the live
    // thread runs, or once train.count slots are done.
    Status step();
    // Slots done since start (driven, missed or skipped).
    uint64_t slots() const;
    // The live thread is driving (false once train.count slots are done).
    bool running() const { return running_; }
    int64_t period_ns() const { return period_ns_; }

    // Runtime faults, for the next slots.
    void miss_next(uint32_t slots = 1);
    void lose_next_edges(uint32_t slots = 1);

  private:
    SimTrigger(SimLine& line, Clock& clock, const SimTriggerConfig& config);
    Status set_train(const PulseTrain& train, int64_t first_slot_ns);
    Status do_slot();  // one slot: sleep to it, drive it (or not), report its edge (or not)
    void run();        // live thread
    int64_t slot_ns(uint64_t slot) const;

    SimLine& line_;
    Clock& clock_;
    SimTriggerConfig config_;

    // Train state: written by arm/start (not running), then used by one driving thread.
    PulseTrain train_;
    std::atomic<bool> armed_{false};  // read by wait_edge
    bool live_ = false;               // the thread drives (set before it starts)
    int64_t first_slot_ns_ = 0;
    int64_t period_ns_ = 0;
    std::atomic<uint64_t> slot_{0};  // read by slots() from any thread
    uint64_t edge_seq_ = 0;
    std::mt19937_64 rng_;

    mutable std::mutex mu_;  // edges, counters, injected faults
    std::condition_variable edge_cv_;
    EdgeRing edges_;  // capacity config_.edge_queue
    TriggerCounters counters_;
    uint32_t inject_miss_ = 0, inject_lose_ = 0;

    std::thread thread_;
    std::atomic<bool> running_{false};
};

}  // namespace skincap::hal::sim
