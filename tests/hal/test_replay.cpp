// SPDX-License-Identifier: Apache-2.0
// The replay backend on a small take written with core's TakeWriter.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <vector>

#include "skincap/core/io/take.hpp"
#include "skincap/hal/paired_capture.hpp"
#include "skincap/hal/replay/replay.hpp"
#include "skincap/hal/sim/sim_clock.hpp"

namespace skincap::hal::replay {
namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 6;
constexpr int64_t kT0 = 7'000'000'000;
const cv::Size kSize(64, 48);

core::StereoCalibration small_calibration() {
    core::StereoCalibration c;
    c.image_size = kSize;
    c.M1 = c.M2 = cv::Matx33d(50, 0, 32, 0, 50, 24, 0, 0, 1);
    c.D1 = cv::Mat::zeros(1, 5, CV_64F);
    c.D2 = cv::Mat::zeros(1, 5, CV_64F);
    c.R = cv::Matx33d::eye();
    c.T_mm = cv::Vec3d(-100, 0, 0);
    return c;
}

core::PairMeta meta_of(int i) {
    core::PairMeta m;
    m.index = uint64_t(i);
    m.trigger_seq = 40 + uint64_t(i);
    m.trigger_ns = kT0 + i * 16'666'667 + (i % 2) * 300'000;  // recorded jitter
    m.left_ts_ns = m.trigger_ns + 150'000;
    m.right_ts_ns = m.trigger_ns + 170'000;
    m.left_seq = uint64_t(i);
    m.right_seq = 1000 + uint64_t(i);
    m.exposure_us = 4000;
    return m;
}

uint8_t pixel(int i, int view) {
    return static_cast<uint8_t>(10 * i + view);
}

class Replay : public ::testing::Test {
  protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() /
               ("skincap_test_replay_" +
                std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::remove_all(dir_.string() + ".partial");
        auto w = core::TakeWriter::create(dir_, small_calibration(), core::FabricInfo{});
        ASSERT_TRUE(w.ok()) << w.error().message;
        for (int i = 0; i < kFrames; ++i) {
            cv::Mat l(kSize, CV_8UC1, cv::Scalar(pixel(i, 0)));
            cv::Mat r(kSize, CV_8UC1, cv::Scalar(pixel(i, 1)));
            auto st = (*w)->write_frame(meta_of(i), l, r);
            ASSERT_TRUE(st.ok()) << st.error().message;
        }
        ASSERT_TRUE((*w)->finish().ok());
        auto src = ReplaySource::open(dir_);
        ASSERT_TRUE(src.ok()) << src.error().message;
        source_ = *src;
    }
    void TearDown() override { fs::remove_all(dir_); }

    std::unique_ptr<ReplayCamera> camera(int view, bool paced, uint32_t buffers = 4) {
        auto cam = ReplayCamera::create(source_, clock_, {"replay", view, paced}).value();
        CameraMode m;
        m.size_px = kSize;
        m.trigger = TriggerMode::free_run;
        m.buffer_count = buffers;
        EXPECT_TRUE(cam->configure(m).ok());
        EXPECT_TRUE(cam->start().ok());
        return cam;
    }

    fs::path dir_;
    std::shared_ptr<ReplaySource> source_;
    sim::SimClock clock_{100};
};

TEST_F(Replay, PlaysRecordedFramesAsFastAsTaken) {
    auto cam = camera(1, false);
    for (int i = 0; i < kFrames; ++i) {
        auto f = cam->wait_frame(0);
        ASSERT_TRUE(f.ok()) << f.error().message;
        EXPECT_EQ(f->sequence(), 1000u + uint64_t(i));
        EXPECT_EQ(f->timestamp_ns(), meta_of(i).right_ts_ns);
        EXPECT_EQ(f->exposure_us(), 4000u);
        EXPECT_EQ(f->image().size(), kSize);
        EXPECT_EQ(f->image().at<uint8_t>(10, 10), pixel(i, 1));
    }
    EXPECT_EQ(cam->wait_frame(0).error().code, Errc::not_found);
    EXPECT_EQ(clock_.now_ns(), 100);  // unpaced: no waiting
}

TEST_F(Replay, PacedAtTheRecordedRate) {
    auto cam = camera(0, true);
    const int64_t start = clock_.now_ns();
    const int64_t origin = meta_of(0).trigger_ns;
    for (int i = 0; i < kFrames; ++i) {
        if (i > 0) {  // not yet due: times out after the timeout, not before
            const int64_t before = clock_.now_ns();
            EXPECT_EQ(cam->wait_frame(1000).error().code, Errc::timeout);
            EXPECT_EQ(clock_.now_ns(), before + 1000);
        }
        auto f = cam->wait_frame(1'000'000'000);
        ASSERT_TRUE(f.ok()) << f.error().message;
        EXPECT_EQ(clock_.now_ns(), start + meta_of(i).left_ts_ns - origin);
        EXPECT_EQ(f->image().at<uint8_t>(0, 0), pixel(i, 0));
    }
}

TEST_F(Replay, HeldBuffersDropWhenPacedAndWaitWhenNot) {
    auto paced = camera(0, true, 1);
    auto held = paced->wait_frame(1'000'000'000);
    ASSERT_TRUE(held.ok());
    EXPECT_EQ(paced->wait_frame(1'000'000'000).error().code, Errc::not_found);
    EXPECT_EQ(paced->counters().dropped_no_buffer, uint64_t(kFrames - 1));

    auto fast = camera(1, false, 1);
    auto a = fast->wait_frame(0);
    ASSERT_TRUE(a.ok());
    EXPECT_EQ(fast->wait_frame(0).error().code, Errc::unavailable);
    a->release();
    auto b = fast->wait_frame(0);
    ASSERT_TRUE(b.ok());
    EXPECT_EQ(b->image().at<uint8_t>(0, 0), pixel(1, 1));  // nothing lost
}

TEST_F(Replay, ModesItCannotPlay) {
    auto cam = ReplayCamera::create(source_, clock_, {}).value();
    CameraMode m;
    m.size_px = kSize;
    EXPECT_EQ(cam->configure(m).error().code, Errc::not_supported);  // external trigger
    m.trigger = TriggerMode::free_run;
    m.size_px = {640, 480};
    EXPECT_EQ(cam->configure(m).error().code, Errc::invalid_argument);
    EXPECT_EQ(cam->start().error().code, Errc::unavailable);
    EXPECT_EQ(cam->set_controls(100, 1.0).error().code, Errc::not_supported);
    auto trig = ReplayTrigger::create(source_, clock_, {}).value();
    EXPECT_EQ(trig->start_pulses(PulseTrain{}).error().code, Errc::not_supported);
    EXPECT_EQ(trig->wait_edge(0).error().code, Errc::unavailable);  // not started
}

TEST_F(Replay, RecordedEdgesAndPairingThroughTheSameLoop) {
    auto left = camera(0, true);
    auto right = camera(1, true);
    auto rig = StereoRig::create(std::move(left), std::move(right)).value();
    auto trig = ReplayTrigger::create(source_, clock_, {}).value();
    ASSERT_TRUE(trig->start().ok());
    core::PairingConfig pc;
    pc.expected_latency_ns = 160'000;
    pc.tolerance_ns = 1'000'000;
    auto cap = PairedCapture::create(*rig, *trig, pc).value();
    std::vector<uint64_t> seqs;
    auto take = [&] {
        // Taking pairs as they come gives the buffers back: a paced replay drops frames otherwise.
        while (auto p = cap->pop_pair()) {
            EXPECT_EQ(p->left.image().at<uint8_t>(0, 0), pixel(int(p->trigger_seq - 40), 0));
            EXPECT_EQ(p->right.image().at<uint8_t>(0, 0), pixel(int(p->trigger_seq - 40), 1));
            seqs.push_back(p->trigger_seq);
        }
    };
    for (int k = 0; k < 4 * kFrames && trig->counters().edges < kFrames; ++k) {
        ASSERT_TRUE(cap->poll(100'000'000).ok());
        take();
    }
    // The last frames are due a little after the last edge: let that time pass.
    clock_.advance_ns(1'000'000);
    ASSERT_TRUE(cap->poll(0).ok());
    cap->flush();
    take();
    EXPECT_EQ(rig->camera(0).counters().dropped_no_buffer, 0u);
    EXPECT_EQ(seqs, (std::vector<uint64_t>{40, 41, 42, 43, 44, 45}));
}

}  // namespace
}  // namespace skincap::hal::replay
