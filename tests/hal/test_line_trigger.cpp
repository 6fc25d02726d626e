// SPDX-License-Identifier: Apache-2.0
// The line trigger (hal's backend, the driver the box's GpiodTrigger is) on sim lines: the pulse
// scheduler's edges (order, levels, widths never short of their deadlines), the edges it reports,
// slave edges from an input line. No timing upper bounds: tests do not depend on the machine's
// speed (the jitter is measured by bench/bench_gpiod_jitter).
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <mutex>
#include <thread>

#include "skincap/hal/backend/line_trigger.hpp"
#include "skincap/hal/sim/gpio_lines.hpp"

namespace skincap::hal {
namespace {

using sim::RecordingLine;
using sim::ScriptedInputLine;

struct Rig {
    RecordingLine* line = nullptr;
    std::unique_ptr<LineTrigger> trigger;
};

Rig master(LineTriggerConfig c = {}) {
    auto line = std::make_unique<RecordingLine>(1024);
    Rig r;
    r.line = line.get();
    c.rt_priority = 0;  // the scheduler's result must not depend on the test's privileges
    r.trigger = LineTrigger::create(c, std::move(line), nullptr).value();
    return r;
}

std::vector<TriggerEdge> wait_edges(Trigger& t, size_t n) {
    std::vector<TriggerEdge> out;
    while (out.size() < n) {
        auto e = t.wait_edge(2'000'000'000);
        if (!e) {
            break;
        }
        out.push_back(*e);
    }
    return out;
}

TEST(PulseScheduler, EdgesNeverPrecedeTheirDeadlines) {
    RecordingLine line(1024);
    PulseScheduler s(line, 0, 200'000);
    std::mutex mu;
    std::vector<uint64_t> slots;  // the slot of each pulse driven (a loaded host may skip some)
    auto on_edge = [&](uint64_t slot, int64_t) {
        std::lock_guard lock(mu);
        slots.push_back(slot);
    };
    const PulseSchedule sched{200.0, 985'740, false, 6};
    ASSERT_TRUE(s.start(sched, monotonic_ns() + 2'000'000, on_edge).ok());
    while (s.running()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    s.stop();
    const auto ch = line.changes();
    const PulseStats st = s.stats();
    ASSERT_EQ(slots.size(), st.pulses);
    EXPECT_EQ(st.pulses + st.missed_slots, 6u);
    ASSERT_EQ(ch.size(), 1 + 2 * slots.size());
    EXPECT_TRUE(ch[0].high);  // idle before the first slot
    for (size_t i = 0; i < slots.size(); ++i) {
        const auto& on = ch[1 + 2 * i];
        const auto& off = ch[2 + 2 * i];
        EXPECT_FALSE(on.high);
        EXPECT_TRUE(off.high);
        // Absolute sleeps never wake early: each edge is at or after its deadline.
        EXPECT_GE(on.t_ns, s.active_deadline_ns(slots[i]));
        EXPECT_GE(off.t_ns, s.idle_deadline_ns(slots[i]));
        EXPECT_GE(off.t_ns - on.t_ns, 0);
    }
    for (uint64_t k = 0; k < 6; ++k) {
        EXPECT_EQ(s.idle_deadline_ns(k) - s.active_deadline_ns(k), 985'740);
    }
    EXPECT_EQ(s.active_deadline_ns(5) - s.active_deadline_ns(0), 5 * 5'000'000);
    EXPECT_EQ(st.line_errors, 0u);
}

TEST(LineTrigger, DrivesActiveLowPulsesAndReportsTheirEdges) {
    Rig r = master();
    const PulseTrain train{200.0, 1000, 5};  // 5 ms period, 1 ms exposure
    const int64_t t0 = monotonic_ns() + 2'000'000;
    ASSERT_TRUE(r.trigger->start_pulses_at(train, t0).ok());
    while (r.trigger->scheduler()->running()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    const auto c = r.trigger->counters();
    EXPECT_EQ(c.pulses + c.missed_slots, 5u);
    EXPECT_EQ(c.edges, c.pulses);
    auto edges = wait_edges(*r.trigger, c.pulses);
    ASSERT_EQ(edges.size(), c.pulses);
    ASSERT_TRUE(r.trigger->stop_pulses().ok());

    const auto ch = r.line->changes();
    ASSERT_EQ(ch.size(), 1u + 2 * c.pulses);  // idle at start, then low/high per pulse
    EXPECT_TRUE(ch[0].high);
    const PulseScheduler& s = *r.trigger->scheduler();
    // The sensor adds 14.26 us to the low time: the line is low 14.26 us less than asked.
    EXPECT_EQ(s.idle_deadline_ns(0) - s.active_deadline_ns(0), 1'000'000 - 14'260);
    EXPECT_EQ(s.active_deadline_ns(0), t0);
    for (size_t k = 0; k < edges.size(); ++k) {
        EXPECT_FALSE(ch[1 + 2 * k].high);  // XTR exposes while low
        EXPECT_TRUE(ch[2 + 2 * k].high);
        EXPECT_EQ(edges[k].sequence, k);
        EXPECT_GE(edges[k].timestamp_ns, t0);
        EXPECT_LE(edges[k].timestamp_ns, ch[1 + 2 * k].t_ns);  // stamped just before the set
    }
    EXPECT_TRUE(r.line->level());  // idle again
}

TEST(LineTrigger, ActiveHighWhenConfigured) {
    LineTriggerConfig c;
    c.active_low = false;
    c.exposure_offset_ns = 0;
    Rig r = master(c);
    // Unbounded trains in these tests: a loaded host may skip a slot, never all of them.
    ASSERT_TRUE(r.trigger->start_pulses(PulseTrain{500.0, 500, 0}).ok());
    ASSERT_EQ(wait_edges(*r.trigger, 1).size(), 1u);
    ASSERT_TRUE(r.trigger->stop_pulses().ok());
    const auto ch = r.line->changes();
    ASSERT_GE(ch.size(), 3u);
    EXPECT_EQ(ch.size(), 1 + 2 * r.trigger->counters().pulses);
    EXPECT_FALSE(ch[0].high);
    EXPECT_TRUE(ch[1].high);
    EXPECT_FALSE(ch[2].high);
    EXPECT_FALSE(r.line->level());
}

TEST(LineTrigger, StopReturnsTheLineToIdleAndEndsTheEdges) {
    Rig r = master();
    ASSERT_TRUE(r.trigger->start_pulses(PulseTrain{100.0, 4000, 0}).ok());
    ASSERT_EQ(wait_edges(*r.trigger, 2).size(), 2u);
    ASSERT_TRUE(r.trigger->stop_pulses().ok());
    EXPECT_TRUE(r.line->level());
    EXPECT_FALSE(r.trigger->scheduler()->running());
    for (auto e = r.trigger->wait_edge(0); e.ok(); e = r.trigger->wait_edge(0)) {
    }
    EXPECT_EQ(r.trigger->wait_edge(1000).error().code, Errc::unavailable);
    // Restart: the edge sequence begins at 0 again.
    ASSERT_TRUE(r.trigger->start_pulses(PulseTrain{100.0, 4000, 0}).ok());
    auto e = wait_edges(*r.trigger, 1);
    ASSERT_EQ(e.size(), 1u);
    EXPECT_EQ(e[0].sequence, 0u);
}

TEST(LineTrigger, RejectsWidthsOutsideThePeriod) {
    Rig r = master();
    EXPECT_EQ(r.trigger->start_pulses(PulseTrain{100.0, 10'015, 1}).error().code,
              Errc::invalid_argument);  // low time (10.015 ms - 14.26 us) over the period
    EXPECT_EQ(r.trigger->start_pulses(PulseTrain{100.0, 10, 1}).error().code,
              Errc::invalid_argument);  // shorter than the sensor's own 14.26 us
    EXPECT_EQ(r.trigger->start_pulses(PulseTrain{0.0, 1000, 1}).error().code,
              Errc::invalid_argument);
    EXPECT_EQ(r.line->changes().size(), 0u);
}

TEST(LineTrigger, RealtimeRefusalIsCountedNotFatal) {
    auto line = std::make_unique<RecordingLine>(64);
    LineTriggerConfig c;
    c.rt_priority = 50;
    auto t = LineTrigger::create(c, std::move(line), nullptr).value();
    ASSERT_TRUE(t->start_pulses(PulseTrain{500.0, 500, 0}).ok());
    ASSERT_EQ(wait_edges(*t, 1).size(), 1u);
    ASSERT_TRUE(t->stop_pulses().ok());
    const PulseStats s = t->pulse_stats();
    // Either way it pulsed; which one depends on the test's privileges.
    EXPECT_EQ(s.realtime ? 0u : 1u, s.realtime_fallbacks);
    EXPECT_GE(s.pulses, 1u);
}

TEST(LineTrigger, SlaveReportsInputEdges) {
    auto in = std::make_unique<ScriptedInputLine>();
    ScriptedInputLine* input = in.get();
    auto t = LineTrigger::create({}, nullptr, std::move(in)).value();
    EXPECT_EQ(t->start_pulses(PulseTrain{}).error().code, Errc::not_supported);
    EXPECT_EQ(t->wait_edge(0).error().code, Errc::timeout);
    input->push({1'000, false});
    input->push({17'000, false});
    auto e = wait_edges(*t, 2);
    ASSERT_EQ(e.size(), 2u);
    EXPECT_EQ(e[0].sequence, 0u);
    EXPECT_EQ(e[0].timestamp_ns, 1'000);
    EXPECT_EQ(e[1].sequence, 1u);
    EXPECT_EQ(e[1].timestamp_ns, 17'000);
    EXPECT_EQ(t->counters().edges, 2u);
}

TEST(LineTrigger, FullEdgeQueueCountsLostEdges) {
    auto in = std::make_unique<ScriptedInputLine>();
    ScriptedInputLine* input = in.get();
    LineTriggerConfig c;
    c.edge_queue = 2;
    auto t = LineTrigger::create(c, nullptr, std::move(in)).value();
    for (int k = 0; k < 5; ++k) {
        input->push({k * 1000, false});
    }
    // The monitor takes all five; none is taken from the trigger, so two fit and three are lost.
    for (int i = 0; i < 1000 && t->counters().edges + t->counters().lost_edges < 5; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    const auto cnt = t->counters();
    EXPECT_EQ(cnt.edges, 2u);
    EXPECT_EQ(cnt.lost_edges, 3u);
    auto e = wait_edges(*t, 2);
    ASSERT_EQ(e.size(), 2u);
    EXPECT_EQ(e[0].timestamp_ns, 0);
    EXPECT_EQ(e[1].sequence, 1u);
    EXPECT_EQ(t->wait_edge(0).error().code, Errc::timeout);
}

TEST(LineTrigger, NeedsALine) {
    EXPECT_EQ(LineTrigger::create({}, nullptr, nullptr).error().code, Errc::invalid_argument);
}

}  // namespace
}  // namespace skincap::hal
