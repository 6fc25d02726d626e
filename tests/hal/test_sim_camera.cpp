// SPDX-License-Identifier: Apache-2.0
#include <gtest/gtest.h>

#include <set>
#include <vector>

#include "sim_test_scene.hpp"
#include "skincap/hal/sim/sim_camera.hpp"
#include "skincap/hal/sim/sim_clock.hpp"
#include "skincap/hal/sim/sim_trigger.hpp"

namespace skincap::hal::sim {
namespace {

using testing::stamped_index;
using testing::stamped_view;
using testing::StampScene;

constexpr int64_t kT0 = 1'000'000'000;
constexpr int64_t kPeriod = 10'000'000;  // 100 Hz
constexpr int64_t kLatency = 120'000;

CameraMode small_mode(uint32_t buffers = 4) {
    CameraMode m;
    m.size_px = {32, 16};
    m.buffer_count = buffers;
    return m;
}

// One camera on a stepped trigger, in virtual time.
struct Bench {
    SimClock clock{kT0};
    SimLine line;
    StampScene scene;
    std::unique_ptr<SimTrigger> trigger;
    std::unique_ptr<SimCamera> cam;

    explicit Bench(SimCameraConfig c = {}, uint32_t buffers = 4) {
        c.latency_ns = c.latency_ns == 0 ? kLatency : c.latency_ns;
        c.scene_epoch_ns = kT0;
        trigger = SimTrigger::create(line, clock, {}).value();
        cam = SimCamera::create(line, scene, clock, c).value();
        EXPECT_TRUE(cam->configure(small_mode(buffers)).ok());
        EXPECT_TRUE(cam->start().ok());
        EXPECT_TRUE(trigger->arm(PulseTrain{100.0, 3000, 0}, kT0).ok());
    }
    void step(int n = 1) {
        for (int k = 0; k < n; ++k) {
            ASSERT_TRUE(trigger->step().ok());
        }
    }
    std::vector<Frame> take() {
        std::vector<Frame> out;
        for (auto f = cam->wait_frame(0); f.ok(); f = cam->wait_frame(0)) {
            out.push_back(std::move(*f));
        }
        return out;
    }
    // Pulse indices the frames were rendered for, in delivery order.
    std::vector<uint64_t> take_indices() {
        std::vector<uint64_t> out;
        for (auto& f : take()) {
            out.push_back(stamped_index(f.image()));
        }
        return out;
    }
};

TEST(SimCamera, ProducesFramesOnlyOnTrigger) {
    Bench b;
    EXPECT_EQ(b.cam->wait_frame(0).error().code, Errc::timeout);
    b.clock.advance_ns(kPeriod / 4);  // time passing is not a trigger
    EXPECT_EQ(b.cam->wait_frame(0).error().code, Errc::timeout);
    EXPECT_TRUE(b.scene.calls().empty());
    b.step();
    EXPECT_EQ(b.take().size(), 1u);
    EXPECT_EQ(b.cam->counters().triggers, 1u);
}

TEST(SimCamera, SequenceTimestampAndExposure) {
    SimCameraConfig c;
    c.view = 1;
    Bench b(c);
    b.clock.sleep_until_ns(kT0);
    b.step(3);
    auto frames = b.take();
    ASSERT_EQ(frames.size(), 3u);
    const auto calls = b.scene.calls();
    for (uint64_t k = 0; k < 3; ++k) {
        const Frame& f = frames[k];
        EXPECT_EQ(f.sequence(), k);
        EXPECT_EQ(f.timestamp_ns(), kT0 + int64_t(k) * kPeriod + kLatency);
        EXPECT_EQ(f.exposure_us(), 3000u);  // the pulse width
        EXPECT_EQ(f.image().size(), cv::Size(32, 16));
        EXPECT_EQ(f.image().type(), CV_8UC1);
        EXPECT_EQ(stamped_view(f.image()), 1);
        EXPECT_EQ(stamped_index(f.image()), k);
        // Rendered at mid-exposure, in scene time (since the epoch).
        EXPECT_EQ(calls[k].t_ns, int64_t(k) * kPeriod + kLatency + 1'500'000);
        EXPECT_EQ(calls[k].view, 1);
    }
}

TEST(SimCamera, BuffersAreRecycledAndNeverAllocatedPerFrame) {
    Bench b({}, 2);
    std::set<const uchar*> seen;
    for (int k = 0; k < 20; ++k) {
        b.step();
        for (auto& f : b.take()) {
            seen.insert(f.image().data);
        }  // released here
    }
    EXPECT_LE(seen.size(), 2u);  // the pool's buffers, over and over
    EXPECT_EQ(b.cam->counters().frames, 20u);
    EXPECT_EQ(b.cam->counters().dropped_no_buffer, 0u);
}

TEST(SimCamera, HoldingEveryBufferDropsFramesAndCounts) {
    Bench b({}, 2);
    b.step(2);
    auto held = b.take();
    ASSERT_EQ(held.size(), 2u);
    EXPECT_EQ(b.cam->free_buffers(), 0u);
    b.step(3);  // nothing to expose into
    EXPECT_TRUE(b.take().empty());
    EXPECT_EQ(b.cam->counters().dropped_no_buffer, 3u);
    held[0].release();  // one back: the next trigger uses it
    EXPECT_EQ(b.cam->free_buffers(), 1u);
    b.step();
    auto next = b.take();
    ASSERT_EQ(next.size(), 1u);
    EXPECT_EQ(next[0].sequence(), 5u);  // the dropped exposures were numbered: a gap
    EXPECT_EQ(stamped_index(next[0].image()), 5u);
}

TEST(SimCamera, UntakenFramesAlsoHoldBuffers) {
    Bench b({}, 2);
    b.step(3);  // nobody calls wait_frame
    EXPECT_EQ(b.cam->counters().dropped_no_buffer, 1u);
    EXPECT_EQ(b.take_indices(), (std::vector<uint64_t>{0, 1}));
}

TEST(SimCamera, DroppedFramesByIndexAndAtRunTime) {
    SimCameraConfig c;
    c.faults.drop_triggers = {1};
    Bench b(c);
    b.step(3);
    b.cam->drop_next(2);
    b.step(3);
    auto frames = b.take();
    ASSERT_EQ(frames.size(), 3u);
    EXPECT_EQ(frames[0].sequence(), 0u);
    EXPECT_EQ(frames[1].sequence(), 2u);  // sequence gap where the frame was lost
    EXPECT_EQ(frames[2].sequence(), 5u);
    EXPECT_EQ(b.cam->counters().dropped_other, 3u);
}

TEST(SimCamera, DropProbabilityIsSeeded) {
    auto run = [](uint64_t seed) {
        SimCameraConfig c;
        c.faults.drop_probability = 0.3;
        c.faults.seed = seed;
        Bench b(c);
        std::vector<uint64_t> got;
        for (int k = 0; k < 200; ++k) {
            b.step();
            for (auto i : b.take_indices()) {
                got.push_back(i);
            }
        }
        return got;
    };
    const auto a = run(9), again = run(9), other = run(10);
    EXPECT_EQ(a, again);
    EXPECT_NE(a, other);
    EXPECT_GT(a.size(), 100u);  // about 140 of 200
    EXPECT_LT(a.size(), 180u);
}

TEST(SimCamera, LateFrameIsDeliveredAfterLaterOnes) {
    SimCameraConfig c;
    c.faults.late_triggers = {1};
    c.faults.late_delay_ns = kPeriod + kPeriod / 2;
    Bench b(c);
    b.step(2);
    EXPECT_EQ(b.take_indices(), (std::vector<uint64_t>{0}));
    b.step();  // 1 not yet due
    EXPECT_EQ(b.take_indices(), (std::vector<uint64_t>{2}));
    b.step();
    auto frames = b.take();
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(stamped_index(frames[0].image()), 1u);  // late, with its own true timestamp
    EXPECT_EQ(frames[0].timestamp_ns(), kT0 + kPeriod + kLatency);
    EXPECT_EQ(stamped_index(frames[1].image()), 3u);

    b.cam->delay_next(kPeriod / 2);  // at run time: due before the next trigger
    b.step(2);
    EXPECT_EQ(b.take_indices(), (std::vector<uint64_t>{4, 5}));
}

// As a real camera, a frame exists only once its exposure has ended and it has been read out:
// latencies from the trigger include the exposure.
TEST(SimCamera, WithReadoutAFrameIsHandedOverAfterItsExposure) {
    SimCameraConfig c;
    c.readout_ns = 500'000;
    Bench b(c);
    b.step();  // pulse 0 at kT0: exposes 3000 us from kT0 + kLatency
    EXPECT_TRUE(b.take().empty());
    const int64_t due = kT0 + kLatency + 3'000'000 + 500'000;
    b.clock.advance_ns(due - 1 - b.clock.now_ns());
    EXPECT_TRUE(b.take().empty());
    b.clock.advance_ns(1);
    auto frames = b.take();
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(stamped_index(frames[0].image()), 0u);
    EXPECT_EQ(frames[0].timestamp_ns(), kT0 + kLatency);  // the exposure's start, as before
    EXPECT_EQ(b.cam->counters().frames, 1u);
    SimCameraConfig bad;
    bad.readout_ns = -2;
    SimClock clock;
    SimLine line;
    StampScene scene;
    auto refused = SimCamera::create(line, scene, clock, bad);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.error().message.find("readout_ns"), std::string::npos)
        << refused.error().message;
}

TEST(SimCamera, StallIgnoresTriggersThenRecovers) {
    SimCameraConfig c;
    c.faults.stall_at_trigger = 1;
    c.faults.stall_triggers = 3;
    Bench b(c);
    b.step(6);
    auto frames = b.take();
    ASSERT_EQ(frames.size(), 3u);
    EXPECT_EQ(stamped_index(frames[1].image()), 4u);
    EXPECT_EQ(frames[1].sequence(), 1u);  // a stalled sensor did not expose: no gap
    EXPECT_EQ(b.cam->counters().missed_triggers, 3u);
    frames.clear();
    b.cam->stall(2);
    b.step(3);
    EXPECT_EQ(b.take_indices(), (std::vector<uint64_t>{8}));
}

TEST(SimCamera, TimestampJitterIsSeededAndBounded) {
    SimCameraConfig c;
    c.timestamp_jitter_ns = 40'000;
    Bench b(c);
    b.step(50);
    auto frames = b.take();  // 4 buffers: the rest dropped
    bool varied = false;
    for (const auto& f : frames) {
        const int64_t k = int64_t(stamped_index(f.image()));
        const int64_t dev = f.timestamp_ns() - (kT0 + k * kPeriod + kLatency);
        EXPECT_LE(std::llabs(dev), 40'000);
        varied |= dev != 0;
    }
    EXPECT_TRUE(varied);
}

TEST(SimCamera, RestartResetsTheSequence) {
    Bench b;
    b.step(3);
    (void)b.take();
    ASSERT_TRUE(b.cam->stop().ok());
    b.step();  // stopped: ignored
    EXPECT_EQ(b.cam->wait_frame(0).error().code, Errc::unavailable);
    ASSERT_TRUE(b.cam->start().ok());
    b.step();
    auto f = b.take();
    ASSERT_EQ(f.size(), 1u);
    EXPECT_EQ(f[0].sequence(), 0u);
    EXPECT_EQ(stamped_index(f[0].image()), 4u);
}

TEST(SimCamera, StopDiscardsQueuedFramesButNotHeldOnes) {
    Bench b({}, 3);
    b.step(2);
    auto held = b.cam->wait_frame(0);
    ASSERT_TRUE(held.ok());
    ASSERT_TRUE(b.cam->stop().ok());
    EXPECT_EQ(b.cam->free_buffers(), 2u);         // the queued one came back
    EXPECT_EQ(stamped_index(held->image()), 0u);  // the held one is still intact
}

TEST(SimCamera, UnsupportedAndMisorderedCalls) {
    SimClock clock;
    SimLine line;
    StampScene scene;
    auto cam = SimCamera::create(line, scene, clock, {}).value();
    EXPECT_EQ(cam->start().error().code, Errc::unavailable);  // before configure
    auto free_run = small_mode();
    free_run.trigger = TriggerMode::free_run;
    EXPECT_EQ(cam->configure(free_run).error().code, Errc::not_supported);
    auto empty = small_mode();
    empty.size_px = {0, 10};
    EXPECT_EQ(cam->configure(empty).error().code, Errc::invalid_argument);
    ASSERT_TRUE(cam->configure(small_mode()).ok());
    EXPECT_EQ(cam->wait_frame(0).error().code, Errc::unavailable);  // not started
    ASSERT_TRUE(cam->start().ok());
    EXPECT_EQ(cam->configure(small_mode()).error().code, Errc::unavailable);
    EXPECT_TRUE(cam->set_controls(2000, 2.0).ok());
    SimCameraConfig bad;
    bad.view = 2;
    EXPECT_EQ(SimCamera::create(line, scene, clock, bad).error().code, Errc::invalid_argument);
}

// A source that resizes the buffer (a bug): the frame must not go out as a reallocated image.
class ResizingScene final : public SceneSource {
  public:
    void render(int, int64_t, uint64_t, cv::Mat& out) override { out.create(8, 8, CV_8UC1); }
};

TEST(SimCamera, SourceReallocatingTheBufferDropsTheFrame) {
    SimClock clock;
    SimLine line;
    ResizingScene scene;
    auto trigger = SimTrigger::create(line, clock, {}).value();
    auto cam = SimCamera::create(line, scene, clock, {}).value();
    ASSERT_TRUE(cam->configure(small_mode(2)).ok());
    ASSERT_TRUE(cam->start().ok());
    ASSERT_TRUE(trigger->arm(PulseTrain{100.0, 3000, 0}, 0).ok());
    ASSERT_TRUE(trigger->step().ok());
    EXPECT_EQ(cam->wait_frame(0).error().code, Errc::timeout);
    EXPECT_EQ(cam->counters().dropped_other, 1u);
    EXPECT_EQ(cam->free_buffers(), 2u);
}

}  // namespace
}  // namespace skincap::hal::sim
