// SPDX-License-Identifier: Apache-2.0
// `skincap sim` end to end: runs the built program, reads the take back with core's TakeReader
// (metadata and ground truth included), and checks that bad arguments fail with a message naming
// the option.
#include <stdlib.h>  // mkdtemp
#include <sys/wait.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "run_skincap.hpp"
#include "skincap/core/io/take.hpp"

namespace {

namespace fs = std::filesystem;

using skincap::test::ProgramRun;
using skincap::test::run_skincap;

std::string slurp(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), {}};
}

class SimCommand : public ::testing::Test {
  protected:
    void SetUp() override {
        std::string templ = (fs::temp_directory_path() / "skincap-sim-XXXXXX").string();
        ASSERT_NE(::mkdtemp(templ.data()), nullptr);
        tmp_ = templ;
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(tmp_, ec);
    }
    std::string out(const char* name) const { return "'" + (tmp_ / name).string() + "'"; }
    fs::path tmp_;
};

TEST_F(SimCommand, WritesATakeWithGroundTruth) {
    const auto run = run_skincap("sim --scenario rest --frames 3 --seed 5 --out " + out("take"));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("3 frames -> 3 pairs"), std::string::npos) << run.output;
    EXPECT_NE(run.output.find((tmp_ / "take").string()), std::string::npos) << run.output;

    auto take = skincap::core::TakeReader::open(tmp_ / "take");
    ASSERT_TRUE(take.ok()) << take.error().message;
    const auto& t = **take;
    ASSERT_EQ(t.frame_count(), 3u);
    ASSERT_TRUE(t.has_metadata());
    ASSERT_TRUE(t.has_ground_truth());
    EXPECT_EQ(t.calibration().image_size, cv::Size(1456, 1088));
    for (size_t i = 0; i < 3; ++i) {
        const auto& m = t.meta(i);
        EXPECT_EQ(m.index, i);
        EXPECT_EQ(m.trigger_seq, i);
        EXPECT_NEAR(double(m.trigger_ns), double(i) * 1e9 / 60.0, 1.0);  // 60 Hz slots from 0
        // Sensor timestamps follow the edge by the simulated latency (150 us +- 20 us jitter).
        EXPECT_NEAR(double(m.left_ts_ns - m.trigger_ns), 150'000.0, 20'001.0);
        EXPECT_NEAR(double(m.right_ts_ns - m.trigger_ns), 150'000.0, 20'001.0);
        EXPECT_EQ(m.exposure_us, 4000u);
        auto f = t.read_frame(i);
        ASSERT_TRUE(f.ok()) << f.error().message;
        auto gt = t.read_ground_truth(i);
        ASSERT_TRUE(gt.ok()) << gt.error().message;
        EXPECT_FALSE(gt->empty());
    }
}

TEST_F(SimCommand, SameSeedSameTake) {
    ASSERT_EQ(run_skincap("sim --scenario bulge --frames 2 --seed 9 --out " + out("a")).exit_code,
              0);
    ASSERT_EQ(run_skincap("sim --scenario bulge --frames 2 --seed 9 --out " + out("b")).exit_code,
              0);
    for (const char* f : {"frames.csv", "left/000001.png", "right/000001.png", "gt/000001.csv"}) {
        EXPECT_EQ(slurp(tmp_ / "a" / f), slurp(tmp_ / "b" / f)) << f;
    }
}

TEST_F(SimCommand, InjectedDropsAreCountedAndTheTakeStaysWhole) {
    const auto run =
        run_skincap("sim --scenario rest --frames 8 --drop-every 4 --out " + out("drops"));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    auto take = skincap::core::TakeReader::open(tmp_ / "drops");
    ASSERT_TRUE(take.ok()) << take.error().message;
    // Left loses frames 3 and 7, right frame 5: three pairs fewer, numbered without gaps.
    EXPECT_EQ((*take)->frame_count(), 5u);
    EXPECT_NE(run.output.find("8 frames -> 5 pairs"), std::string::npos) << run.output;
    EXPECT_NE(run.output.find("drops: left 2, right 1"), std::string::npos) << run.output;
    EXPECT_EQ((*take)->meta(3).trigger_seq, 4u);
}

TEST_F(SimCommand, BadArgumentsNameTheOption) {
    struct Case {
        std::string args, expect;
    };
    const Case cases[] = {
        {"sim --scenario nosuch --frames 3 --out " + out("x"), "--scenario"},
        {"sim --scenario rest --frames 0 --out " + out("x"), "--frames"},
        {"sim --scenario rest --frames -2 --out " + out("x"), "--frames"},
        {"sim --scenario rest --frames 3 --out '" + tmp_.string() + "'", "already exists"},
        {"sim --scenario rest --frames 3 --fps 0 --out " + out("x"), "--fps"},
        {"sim --scenario rest --frames 3", "--out"},
    };
    for (const auto& c : cases) {
        const auto run = run_skincap(c.args);
        EXPECT_NE(run.exit_code, 0) << c.args;
        EXPECT_NE(run.output.find(c.expect), std::string::npos) << c.args << "\n" << run.output;
    }
    EXPECT_FALSE(fs::exists(tmp_ / "x"));
    EXPECT_FALSE(fs::exists(tmp_ / "x.partial"));
}

}  // namespace
