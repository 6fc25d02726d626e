// SPDX-License-Identifier: Apache-2.0
#include <gtest/gtest.h>

#include <vector>

#include "skincap/hal/sim/sim_clock.hpp"
#include "skincap/hal/sim/sim_trigger.hpp"

namespace skincap::hal::sim {
namespace {

constexpr int64_t kT0 = 5'000'000'000;
constexpr int64_t kPeriod = 10'000'000;  // 100 Hz

PulseTrain train(uint64_t count = 0) {
    return PulseTrain{100.0, 2000, count};
}

std::vector<TriggerEdge> drain(SimTrigger& t) {
    std::vector<TriggerEdge> out;
    for (auto e = t.wait_edge(0); e.ok(); e = t.wait_edge(0)) {
        out.push_back(*e);
    }
    return out;
}

struct Rec {
    std::vector<SimPulse> pulses;
    int token = 0;
    SimLine& line;
    explicit Rec(SimLine& l) : line(l) {
        token = line.subscribe([this](const SimPulse& p) { pulses.push_back(p); });
    }
    ~Rec() { line.unsubscribe(token); }
};

TEST(SimClock, JumpsForwardOnly) {
    SimClock c(100);
    EXPECT_EQ(c.now_ns(), 100);
    c.sleep_until_ns(5000);
    EXPECT_EQ(c.now_ns(), 5000);
    c.sleep_until_ns(10);  // the past: no change
    EXPECT_EQ(c.now_ns(), 5000);
    c.advance_ns(7);
    EXPECT_EQ(c.now_ns(), 5007);
}

TEST(SimTrigger, StepsDrivePulsesAtTheRate) {
    SimClock clock(kT0);
    SimLine line;
    Rec rec(line);
    auto t = SimTrigger::create(line, clock, {}).value();
    EXPECT_EQ(t->step().error().code, Errc::unavailable);  // not armed
    ASSERT_TRUE(t->arm(train(3), kT0).ok());
    EXPECT_EQ(t->period_ns(), kPeriod);
    for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(t->step().ok());
        EXPECT_EQ(clock.now_ns(), kT0 + k * kPeriod);  // virtual time jumped to the slot
    }
    EXPECT_EQ(t->step().error().code, Errc::unavailable);  // count reached
    auto edges = drain(*t);
    ASSERT_EQ(edges.size(), 3u);
    for (uint64_t k = 0; k < 3; ++k) {
        EXPECT_EQ(edges[k].sequence, k);
        EXPECT_EQ(edges[k].timestamp_ns, kT0 + int64_t(k) * kPeriod);
        EXPECT_EQ(rec.pulses[k].rise_ns, edges[k].timestamp_ns);
        EXPECT_EQ(rec.pulses[k].width_ns, 2'000'000);
    }
    EXPECT_EQ(t->counters().pulses, 3u);
    EXPECT_EQ(t->wait_edge(0).error().code, Errc::timeout);
}

TEST(SimTrigger, JitterIsSeededAndBounded) {
    auto rises = [](uint64_t seed) {
        SimClock clock(kT0);
        SimLine line;
        SimTriggerConfig c;
        c.faults.jitter_ns = 300'000;
        c.faults.seed = seed;
        auto t = SimTrigger::create(line, clock, c).value();
        EXPECT_TRUE(t->arm(train(), kT0).ok());
        std::vector<int64_t> out;
        for (int k = 0; k < 50; ++k) {
            EXPECT_TRUE(t->step().ok());
        }
        for (const auto& e : drain(*t)) {
            out.push_back(e.timestamp_ns);
        }
        return out;
    };
    const auto a = rises(1), b = rises(1), c = rises(2);
    ASSERT_EQ(a.size(), 50u);
    EXPECT_EQ(a, b);
    EXPECT_NE(a, c);
    for (size_t k = 0; k < a.size(); ++k) {
        EXPECT_LE(std::llabs(a[k] - (kT0 + int64_t(k) * kPeriod)), 300'000);
    }
}

TEST(SimTrigger, MissedSlotsDriveNothing) {
    SimClock clock(kT0);
    SimLine line;
    Rec rec(line);
    SimTriggerConfig c;
    c.faults.miss_slots = {1};
    auto t = SimTrigger::create(line, clock, c).value();
    ASSERT_TRUE(t->arm(train(), kT0).ok());
    for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(t->step().ok());
    }
    t->miss_next();
    ASSERT_TRUE(t->step().ok());  // slot 3, injected at run time
    ASSERT_TRUE(t->step().ok());
    const auto edges = drain(*t);
    ASSERT_EQ(edges.size(), 3u);
    EXPECT_EQ(edges[0].timestamp_ns, kT0);
    EXPECT_EQ(edges[1].timestamp_ns, kT0 + 2 * kPeriod);
    EXPECT_EQ(edges[2].timestamp_ns, kT0 + 4 * kPeriod);
    EXPECT_EQ(edges[1].sequence, 1u);  // no pulse, so no gap in the edge sequence
    EXPECT_EQ(rec.pulses.size(), 3u);
    EXPECT_EQ(t->counters().missed_slots, 2u);
    EXPECT_EQ(t->slots(), 5u);
}

TEST(SimTrigger, LostEdgesStillFireTheLine) {
    SimClock clock(kT0);
    SimLine line;
    Rec rec(line);
    SimTriggerConfig c;
    c.faults.lose_edge_slots = {1};
    auto t = SimTrigger::create(line, clock, c).value();
    ASSERT_TRUE(t->arm(train(), kT0).ok());
    for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(t->step().ok());
    }
    t->lose_next_edges();
    ASSERT_TRUE(t->step().ok());
    const auto edges = drain(*t);
    ASSERT_EQ(edges.size(), 2u);
    EXPECT_EQ(edges[0].sequence, 0u);
    EXPECT_EQ(edges[1].sequence, 2u);  // the gap shows the lost edge
    EXPECT_EQ(rec.pulses.size(), 4u);
    EXPECT_EQ(t->counters().lost_edges, 2u);
}

TEST(SimTrigger, FullEdgeQueueLosesAndCounts) {
    SimClock clock(kT0);
    SimLine line;
    SimTriggerConfig c;
    c.edge_queue = 2;
    auto t = SimTrigger::create(line, clock, c).value();
    ASSERT_TRUE(t->arm(train(), kT0).ok());
    for (int k = 0; k < 5; ++k) {
        ASSERT_TRUE(t->step().ok());
    }
    EXPECT_EQ(drain(*t).size(), 2u);
    EXPECT_EQ(t->counters().lost_edges, 3u);
}

TEST(SimTrigger, RejectsUnusableTrains) {
    SimClock clock;
    SimLine line;
    auto t = SimTrigger::create(line, clock, {}).value();
    EXPECT_EQ(t->arm(PulseTrain{0.0, 100, 0}, 0).error().code, Errc::invalid_argument);
    EXPECT_EQ(t->arm(PulseTrain{100.0, 10'000, 0}, 0).error().code, Errc::invalid_argument);
    SimTriggerConfig c;
    c.faults.jitter_ns = kPeriod / 2;
    auto j = SimTrigger::create(line, clock, c).value();
    EXPECT_EQ(j->arm(train(), 0).error().code, Errc::invalid_argument);
    c.faults.miss_probability = 2;
    EXPECT_FALSE(SimTrigger::create(line, clock, c).ok());
}

TEST(SimTrigger, LiveThreadOnVirtualTime) {
    SimClock clock(kT0);
    SimLine line;
    auto t = SimTrigger::create(line, clock, {}).value();
    ASSERT_TRUE(t->start_pulses(train(20)).ok());
    EXPECT_EQ(t->step().error().code, Errc::unavailable);  // the thread owns the line
    std::vector<TriggerEdge> edges;
    while (edges.size() < 20) {
        auto e = t->wait_edge(10'000'000'000);  // generous: only completeness is asserted
        ASSERT_TRUE(e.ok()) << e.error().message;
        edges.push_back(*e);
    }
    ASSERT_TRUE(t->stop_pulses().ok());
    for (uint64_t k = 0; k < edges.size(); ++k) {
        EXPECT_EQ(edges[k].sequence, k);
        EXPECT_EQ(edges[k].timestamp_ns, kT0 + int64_t(k) * kPeriod);
    }
    EXPECT_EQ(t->wait_edge(0).error().code, Errc::unavailable);
}

TEST(SimTrigger, RestartsAfterALiveTrainEndedByItself) {
    SimClock clock(kT0);
    SimLine line;
    auto t = SimTrigger::create(line, clock, {}).value();
    ASSERT_TRUE(t->start_pulses(train(3)).ok());
    for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(t->wait_edge(10'000'000'000).ok());
    }
    ASSERT_TRUE(t->start_pulses(train(2)).ok());  // the finished thread is joined, not leaked
    for (int k = 0; k < 2; ++k) {
        auto e = t->wait_edge(10'000'000'000);
        ASSERT_TRUE(e.ok());
        EXPECT_EQ(e->sequence, uint64_t(k));  // a new train numbers from 0
    }
    ASSERT_TRUE(t->stop_pulses().ok());
    ASSERT_TRUE(t->arm(train(1), clock.now_ns()).ok());  // and stepping works again
    EXPECT_TRUE(t->step().ok());
}

TEST(SimTrigger, LiveThreadOnRealTime) {
    SystemClock clock;
    SimLine line;
    auto t = SimTrigger::create(line, clock, {}).value();
    ASSERT_TRUE(t->start_pulses(PulseTrain{500.0, 100, 0}).ok());  // endless: skips only delay
    std::vector<TriggerEdge> edges;
    for (int k = 0; k < 5; ++k) {
        auto e = t->wait_edge(10'000'000'000);
        ASSERT_TRUE(e.ok()) << e.error().message;
        edges.push_back(*e);
    }
    ASSERT_TRUE(t->stop_pulses().ok());
    // On a busy machine slots may be skipped, never early: timestamps keep their slot spacing.
    for (size_t k = 1; k < edges.size(); ++k) {
        EXPECT_GE(edges[k].timestamp_ns - edges[k - 1].timestamp_ns, 2'000'000 - 1);
    }
    ASSERT_TRUE(t->stop_pulses().ok());  // idempotent
}

}  // namespace
}  // namespace skincap::hal::sim
