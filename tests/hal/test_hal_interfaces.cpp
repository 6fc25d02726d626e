// SPDX-License-Identifier: Apache-2.0
// The backend-neutral parts of hal: clock, frames and their buffers, the frame queue, the rig.
#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "skincap/hal/backend/buffer_pool.hpp"
#include "skincap/hal/backend/edge_ring.hpp"
#include "skincap/hal/backend/frame_queue.hpp"
#include "skincap/hal/camera.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/stereo_rig.hpp"
#include "skincap/hal/trigger.hpp"

namespace skincap::hal {
namespace {

// The backends' edge queue: oldest first, the newest refused when full, wrapping around.
TEST(EdgeRing, FifoRefusesWhenFullAndWraps) {
    EdgeRing r(2);
    EXPECT_TRUE(r.empty());
    EXPECT_FALSE(r.pop());
    EXPECT_TRUE(r.push({0, 100}));
    EXPECT_TRUE(r.push({1, 200}));
    EXPECT_FALSE(r.push({2, 300}));  // full: the caller counts it lost
    EXPECT_EQ(r.pop()->sequence, 0u);
    EXPECT_TRUE(r.push({3, 400}));  // wraps
    EXPECT_EQ(r.pop()->timestamp_ns, 200);
    EXPECT_EQ(r.pop()->sequence, 3u);
    EXPECT_TRUE(r.empty());
    EXPECT_TRUE(r.push({4, 500}));
    r.clear();
    EXPECT_FALSE(r.pop());
    EdgeRing one(0);  // at least one slot
    EXPECT_TRUE(one.push({0, 1}));
    EXPECT_FALSE(one.push({1, 2}));
}

TEST(SystemClock, IsMonotonicAndSleeps) {
    SystemClock clock;
    const int64_t t0 = clock.now_ns();
    clock.sleep_until_ns(t0 + 2'000'000);
    const int64_t t1 = clock.now_ns();
    EXPECT_GE(t1, t0 + 2'000'000);  // only a lower bound: machine speed must not matter
    clock.sleep_until_ns(t0);       // in the past: returns at once
    EXPECT_GE(clock.now_ns(), t1);
}

TEST(Frame, ReleaseReturnsTheBufferOnce) {
    auto pool = BufferPool::create(2, cv::Size(8, 4));
    ASSERT_EQ(pool->free_count(), 2u);
    auto i = pool->acquire();
    ASSERT_TRUE(i.has_value());
    pool->buffer(*i).setTo(42);
    Frame f = pool->make_frame(*i, FrameInfo{7, 1000, 4000, 1.0});
    EXPECT_EQ(pool->free_count(), 1u);
    EXPECT_TRUE(f.valid());
    EXPECT_EQ(f.sequence(), 7u);
    EXPECT_EQ(f.timestamp_ns(), 1000);
    EXPECT_EQ(f.exposure_us(), 4000u);
    // A view on the pool's buffer, not a copy.
    EXPECT_EQ(f.image().data, pool->buffer(*i).data);
    EXPECT_EQ(f.image().at<uint8_t>(0, 0), 42);

    Frame g = std::move(f);   // moving transfers the buffer, does not return it
    EXPECT_FALSE(f.valid());  // NOLINT(bugprone-use-after-move): moved-from state is specified
    EXPECT_EQ(pool->free_count(), 1u);
    g.release();
    EXPECT_EQ(pool->free_count(), 2u);
    g.release();        // idempotent
    pool->recycle(*i);  // a stray second return is ignored
    EXPECT_EQ(pool->free_count(), 2u);
}

TEST(Frame, OutlivesItsPoolOwner) {
    Frame f;
    {
        auto pool = BufferPool::create(1, cv::Size(4, 4));
        f = pool->make_frame(*pool->acquire(), FrameInfo{});
    }  // the camera's reference is gone; the frame keeps the memory alive
    ASSERT_TRUE(f.valid());
    EXPECT_EQ(f.image().rows, 4);
    f.release();
}

TEST(Frame, PoolExhaustsAndRecovers) {
    auto pool = BufferPool::create(3, cv::Size(4, 4));
    std::vector<Frame> held;
    for (int k = 0; k < 3; ++k) {
        held.push_back(pool->make_frame(*pool->acquire(), FrameInfo{}));
    }
    EXPECT_FALSE(pool->acquire().has_value());
    held.pop_back();
    EXPECT_TRUE(pool->acquire().has_value());
}

TEST(FrameQueue, TimesOutWhenEmptyAndUnavailableWhenClosed) {
    auto pool = BufferPool::create(2, cv::Size(4, 4));
    FrameQueue q(2);
    auto closed = q.pop(0);
    ASSERT_FALSE(closed.ok());
    EXPECT_EQ(closed.error().code, Errc::unavailable);
    EXPECT_FALSE(q.push(pool->make_frame(*pool->acquire(), FrameInfo{})));  // closed: dropped
    EXPECT_EQ(pool->free_count(), 2u);

    q.set_open(true);
    auto empty = q.pop(1'000'000);
    ASSERT_FALSE(empty.ok());
    EXPECT_EQ(empty.error().code, Errc::timeout);

    EXPECT_TRUE(q.push(pool->make_frame(*pool->acquire(), FrameInfo{1, 10, 0, 1})));
    EXPECT_TRUE(q.push(pool->make_frame(*pool->acquire(), FrameInfo{2, 20, 0, 1})));
    auto a = q.pop(0);
    ASSERT_TRUE(a.ok());
    EXPECT_EQ(a->sequence(), 1u);  // FIFO
    q.set_open(false);             // drops what is queued, returns its buffer
    EXPECT_EQ(pool->free_count(), 1u);
}

TEST(FrameQueue, WakesAWaiterFromAnotherThread) {
    auto pool = BufferPool::create(1, cv::Size(4, 4));
    FrameQueue q(1);
    q.set_open(true);
    std::thread producer([&] {
        q.push(pool->make_frame(*pool->acquire(), FrameInfo{5, 0, 0, 1}));
    });
    auto f = q.pop(10'000'000'000);  // generous: only waking matters, not how fast
    producer.join();
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->sequence(), 5u);
}

// A camera that only records calls; start can be made to fail.
class FakeCamera final : public Camera {
  public:
    FakeCamera(std::string id, bool fail_start) : id_(std::move(id)), fail_start_(fail_start) {}
    const std::string& id() const override { return id_; }
    Status configure(const CameraMode& m) override {
        mode_ = m;
        ++configured;
        return {};
    }
    const CameraMode& mode() const override { return mode_; }
    Status start() override {
        if (fail_start_) {
            return make_error(Errc::io_error, id_ + ": cannot start");
        }
        running = true;
        return {};
    }
    Status stop() override {
        running = false;
        return {};
    }
    Result<Frame> wait_frame(int64_t) override { return make_error(Errc::timeout, "none"); }
    CameraCounters counters() const override { return {}; }

    int configured = 0;
    bool running = false;

  private:
    std::string id_;
    bool fail_start_;
    CameraMode mode_;
};

TEST(StereoRig, NeedsTwoCameras) {
    auto r = StereoRig::create(std::make_unique<FakeCamera>("l", false), nullptr);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::invalid_argument);
}

TEST(StereoRig, StartsBothOrNeither) {
    auto l = std::make_unique<FakeCamera>("l", false);
    auto* left = l.get();
    auto rig = StereoRig::create(std::move(l), std::make_unique<FakeCamera>("r", true)).value();
    CameraMode m;
    m.size_px = {32, 16};
    ASSERT_TRUE(rig->configure(m).ok());
    EXPECT_EQ(left->configured, 1);
    EXPECT_EQ(rig->camera(1).mode().size_px, cv::Size(32, 16));
    auto st = rig->start();
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.error().code, Errc::io_error);
    EXPECT_FALSE(left->running);  // rolled back
}

class EdgelessTrigger final : public Trigger {
  public:
    const std::string& id() const override { return id_; }
    TriggerCounters counters() const override { return {}; }

  private:
    std::string id_ = "edgeless";
};

TEST(OptionalAbilities, AnswerNotSupported) {
    EdgelessTrigger t;
    EXPECT_EQ(t.start_pulses(PulseTrain{}).error().code, Errc::not_supported);
    EXPECT_EQ(t.stop_pulses().error().code, Errc::not_supported);
    auto e = t.wait_edge(0);
    ASSERT_FALSE(e.ok());
    EXPECT_EQ(e.error().code, Errc::not_supported);
    EXPECT_NE(e.error().message.find("edgeless"), std::string::npos);
    FakeCamera c("cam", false);
    EXPECT_EQ(c.set_controls(1000, 2.0).error().code, Errc::not_supported);
}

}  // namespace
}  // namespace skincap::hal
