// SPDX-License-Identifier: Apache-2.0
// sim trigger -> two sim cameras -> PairedCapture (core::FramePairer), with faults injected: no
// pair is ever mis-paired (the pixels say which pulse each image was rendered for) and drops are
// counted.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "sim_test_scene.hpp"
#include "skincap/hal/paired_capture.hpp"
#include "skincap/hal/sim/sim_clock.hpp"
#include "skincap/hal/sim/sim_rig.hpp"

namespace skincap::hal::sim {
namespace {

using testing::stamped_index;
using testing::stamped_view;
using testing::StampScene;

constexpr int64_t kLatency = 200'000;

SimRigConfig rig_config(double rate_hz = 60.0) {
    SimRigConfig c;
    c.mode.size_px = {32, 16};
    c.mode.buffer_count = 6;
    c.train = PulseTrain{rate_hz, 4000, 0};
    c.trigger.faults.jitter_ns = 500'000;
    c.left.latency_ns = c.right.latency_ns = kLatency;
    c.left.timestamp_jitter_ns = c.right.timestamp_jitter_ns = 50'000;
    c.left.faults.seed = 11;
    c.right.faults.seed = 12;
    return c;
}

core::PairingConfig pairing() {
    core::PairingConfig p;
    p.expected_latency_ns = kLatency;
    p.tolerance_ns = 1'000'000;
    p.max_pending_edges = 8;
    p.max_pending_frames = 8;
    return p;
}

void expect_well_paired(const StereoFrame& p) {
    ASSERT_TRUE(p.left.valid() && p.right.valid());
    EXPECT_EQ(stamped_view(p.left.image()), 0);
    EXPECT_EQ(stamped_view(p.right.image()), 1);
    // Both images were rendered for the pulse whose edge the pair names.
    ASSERT_EQ(stamped_index(p.left.image()), p.trigger_seq);
    ASSERT_EQ(stamped_index(p.right.image()), p.trigger_seq);
    EXPECT_EQ(p.left_stamp.timestamp_ns, p.left.timestamp_ns());
}

TEST(SimPipeline, CleanRigPairsEveryPulse) {
    SimClock clock(0);
    StampScene scene;
    auto rig = SimRig::create(rig_config(), scene, clock).value();
    auto cap = PairedCapture::create(rig->cameras(), rig->trigger(), pairing()).value();
    ASSERT_TRUE(rig->start(RunMode::stepped).ok());
    uint64_t pairs = 0;
    for (int k = 0; k < 100; ++k) {
        ASSERT_TRUE(rig->step().ok());
        ASSERT_TRUE(cap->poll(0).ok());
        while (auto p = cap->pop_pair()) {
            expect_well_paired(*p);
            EXPECT_EQ(p->trigger_seq, pairs);
            ++pairs;
        }
    }
    cap->flush();
    while (auto p = cap->pop_pair()) {
        expect_well_paired(*p);
        ++pairs;
    }
    EXPECT_EQ(pairs, 100u);
    EXPECT_EQ(cap->counters().pairs, 100u);
    EXPECT_EQ(rig->camera(0).counters().frames, 100u);
}

TEST(SimPipeline, FaultsNeverMisPairAndAreCounted) {
    SimClock clock(0);
    StampScene scene;
    auto cfg = rig_config();
    cfg.left.faults.drop_probability = 0.02;
    cfg.right.faults.late_probability = 0.02;
    cfg.right.faults.late_delay_ns = 40'000'000;
    cfg.trigger.faults.miss_probability = 0.01;
    cfg.trigger.faults.lose_edge_probability = 0.01;
    auto rig = SimRig::create(cfg, scene, clock).value();
    auto cap = PairedCapture::create(rig->cameras(), rig->trigger(), pairing()).value();
    ASSERT_TRUE(rig->start(RunMode::stepped).ok());

    std::mt19937_64 rng(2024);
    std::uniform_int_distribution<int> pick(0, 99);
    std::vector<StereoFrame> held;  // a slow consumer now and then starves the cameras
    uint64_t pairs = 0;
    const int kSteps = 3000;
    for (int k = 0; k < kSteps; ++k) {
        switch (pick(rng)) {
            case 0:
                rig->camera(0).drop_next();
                break;
            case 1:
                rig->camera(1).drop_next(2);
                break;
            case 2:
                rig->camera(0).stall(static_cast<uint32_t>(pick(rng) % 20));
                break;
            case 3:
                rig->camera(1).delay_next(25'000'000);
                break;
            case 4:
                rig->trigger().miss_next();
                break;
            case 5:
                rig->trigger().lose_next_edges();
                break;
            default:
                break;
        }
        ASSERT_TRUE(rig->step().ok());
        ASSERT_TRUE(cap->poll(0).ok());
        while (auto p = cap->pop_pair()) {
            expect_well_paired(*p);
            ++pairs;
            if (pick(rng) < 3) {
                held.push_back(std::move(*p));
            }
        }
        if (held.size() > 5 || pick(rng) < 10) {
            held.clear();
        }
    }
    held.clear();
    cap->flush();
    while (auto p = cap->pop_pair()) {
        expect_well_paired(*p);
        ++pairs;
    }

    const auto& c = cap->counters();
    const auto l = rig->camera(0).counters(), r = rig->camera(1).counters();
    const auto t = rig->trigger().counters();
    EXPECT_EQ(c.pairs, pairs);
    EXPECT_GT(pairs, uint64_t{kSteps} * 3 / 4);
    // Every fault showed up and was counted where it happened.
    EXPECT_GT(l.dropped_other, 0u);
    EXPECT_GT(l.missed_triggers, 0u);
    EXPECT_GT(l.dropped_no_buffer + r.dropped_no_buffer, 0u);
    EXPECT_GT(t.missed_slots, 0u);
    EXPECT_GT(t.lost_edges, 0u);
    EXPECT_GT(c.dropped_missing_left, 0u);
    EXPECT_GT(c.dropped_missing_right, 0u);
    EXPECT_GT(c.late, 0u);
    EXPECT_GT(c.unmatched_frames, 0u);  // frames of pulses whose edge was lost
    EXPECT_GT(c.sequence_gaps_left, 0u);
    // Every reported edge is accounted for exactly once.
    EXPECT_EQ(c.edges, t.edges);
    EXPECT_EQ(c.edges, c.pairs + c.dropped_missing_left + c.dropped_missing_right +
                           c.dropped_missing_both + c.dropped_duplicate);
    // And every frame a camera delivered reached the pairer.
    EXPECT_EQ(c.frames_left, l.frames);
    EXPECT_EQ(c.frames_right, r.frames);
    // Nothing leaked: all buffers back in the pools.
    ASSERT_TRUE(rig->stop().ok());
    EXPECT_EQ(rig->camera(0).free_buffers(), 6u);
    EXPECT_EQ(rig->camera(1).free_buffers(), 6u);
}

TEST(SimPipeline, SameSeedSameRun) {
    auto run = [] {
        SimClock clock(0);
        StampScene scene;
        auto cfg = rig_config();
        cfg.left.faults.drop_probability = 0.1;
        cfg.right.faults.stall_at_trigger = 30;
        cfg.right.faults.stall_triggers = 15;
        cfg.trigger.faults.miss_probability = 0.05;
        auto rig = SimRig::create(cfg, scene, clock).value();
        auto cap = PairedCapture::create(rig->cameras(), rig->trigger(), pairing()).value();
        EXPECT_TRUE(rig->start(RunMode::stepped).ok());
        std::vector<uint64_t> seqs;
        for (int k = 0; k < 200; ++k) {
            EXPECT_TRUE(rig->step().ok());
            EXPECT_TRUE(cap->poll(0).ok());
            while (auto p = cap->pop_pair()) {
                seqs.push_back(p->trigger_seq);
            }
        }
        return seqs;
    };
    const auto a = run();
    EXPECT_EQ(a, run());
    EXPECT_GT(a.size(), 100u);
}

TEST(SimPipeline, LiveRigInRealTime) {
    SystemClock clock;
    StampScene scene;
    auto cfg = rig_config(200.0);
    cfg.trigger.faults.jitter_ns = 0;
    auto rig = SimRig::create(cfg, scene, clock).value();
    auto cap = PairedCapture::create(rig->cameras(), rig->trigger(), pairing()).value();
    ASSERT_TRUE(rig->start(RunMode::live).ok());
    EXPECT_EQ(rig->step().error().code, Errc::unavailable);
    uint64_t pairs = 0;
    // No timing assertions: a loaded machine may skip slots, which is counted, not wrong.
    const int64_t give_up = clock.now_ns() + 20'000'000'000;
    while (pairs < 20 && clock.now_ns() < give_up) {
        ASSERT_TRUE(cap->poll(100'000'000).ok());
        while (auto p = cap->pop_pair()) {
            expect_well_paired(*p);
            ++pairs;
        }
    }
    ASSERT_TRUE(rig->stop().ok());
    EXPECT_GE(pairs, 20u);
}

TEST(SimPipeline, EdgelessTriggerIsAnError) {
    // PairedCapture needs edges; a trigger that cannot give them says so and the loop reports it.
    class NoEdges final : public Trigger {
      public:
        const std::string& id() const override { return id_; }
        TriggerCounters counters() const override { return {}; }
        std::string id_ = "no-edges";
    } trigger;
    SimClock clock(0);
    StampScene scene;
    auto rig = SimRig::create(rig_config(), scene, clock).value();
    auto cap = PairedCapture::create(rig->cameras(), trigger, pairing()).value();
    auto st = cap->poll(0);
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.error().code, Errc::not_supported);
}

}  // namespace
}  // namespace skincap::hal::sim
