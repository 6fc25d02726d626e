// SPDX-License-Identifier: Apache-2.0
// `skincap calibrate` end to end: runs the built program on OpenCV's sample pairs, checks its
// output and exit code, and reads calib.yml back with the take's reader and with cv::FileStorage.
#include <stdlib.h>  // mkdtemp
#include <sys/wait.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "run_skincap.hpp"
#include "skincap/core/base/calibration.hpp"
#include "skincap/core/io/calibration_file.hpp"

namespace {

namespace fs = std::filesystem;

const fs::path kDir = SKINCAP_SHARED_DIR "/data/opencv-stereo-chessboard";

using skincap::test::ProgramRun;
using skincap::test::quoted;
using skincap::test::run_skincap;

class CalibrateCommand : public ::testing::Test {
  protected:
    void SetUp() override {
        if (!fs::is_directory(kDir))
            GTEST_SKIP() << "sample pairs absent: " << kDir;
        std::string templ = (fs::temp_directory_path() / "skincap-calibrate-XXXXXX").string();
        ASSERT_NE(::mkdtemp(templ.data()), nullptr);
        tmp_ = templ;
    }
    void TearDown() override {
        std::error_code ec;
        if (!tmp_.empty())
            fs::remove_all(tmp_, ec);
    }

    std::string sample_args(const fs::path& out) const {
        return "calibrate --left " + quoted(kDir / "left*.jpg") + " --right " +
               quoted(kDir / "right*.jpg") + " --board 9x6 --square 25 --out " + quoted(out);
    }

    fs::path tmp_;
};

TEST_F(CalibrateCommand, CalibratesSamplePairsAndWritesCalibYml) {
    const fs::path out = tmp_ / "calib.yml";
    const ProgramRun run = run_skincap(sample_args(out));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("pair 1/13 left01.jpg right01.jpg: found"), std::string::npos)
        << run.output;
    EXPECT_NE(run.output.find("pair 13/13 left14.jpg right14.jpg: found"), std::string::npos);
    EXPECT_NE(run.output.find("left09.jpg right09.jpg: 0."), std::string::npos);  // per-pair RMS
    EXPECT_NE(run.output.find("left camera RMS: "), std::string::npos);
    EXPECT_NE(run.output.find("right camera RMS: "), std::string::npos);
    EXPECT_NE(run.output.find("wrote " + out.string()), std::string::npos);

    std::smatch m;
    ASSERT_TRUE(std::regex_search(
        run.output, m, std::regex(R"(stereo RMS: ([0-9.]+) px \(13 of 13 pairs used\))")))
        << run.output;
    EXPECT_LT(std::stod(m[1].str()), 0.3);
    ASSERT_TRUE(std::regex_search(run.output, m, std::regex(R"(baseline: ([0-9.]+) mm)")));
    const double printed_baseline_mm = std::stod(m[1].str());
    EXPECT_GT(printed_baseline_mm, 70.0);
    EXPECT_LT(printed_baseline_mm, 100.0);

    // The take's own reader.
    auto calib = skincap::core::read_calibration(out);
    ASSERT_TRUE(calib.ok()) << calib.error().message;
    EXPECT_EQ(calib->image_size, cv::Size(640, 480));
    EXPECT_NEAR(cv::norm(calib->T_mm), printed_baseline_mm, 0.01);
    EXPECT_LT(cv::norm(calib->R.t() * calib->R - cv::Matx33d::eye(), cv::NORM_INF), 1e-6);

    // And the raw keys, independently of that reader.
    cv::FileStorage fs(out.string(), cv::FileStorage::READ);
    ASSERT_TRUE(fs.isOpened());
    EXPECT_EQ(static_cast<int>(fs["image_width"]), 640);
    EXPECT_EQ(static_cast<int>(fs["image_height"]), 480);
    cv::Mat m1, d1, m2, d2, r, t;
    fs["M1"] >> m1;
    fs["D1"] >> d1;
    fs["M2"] >> m2;
    fs["D2"] >> d2;
    fs["R"] >> r;
    fs["T"] >> t;
    EXPECT_EQ(m1.size(), cv::Size(3, 3));
    EXPECT_EQ(m2.size(), cv::Size(3, 3));
    EXPECT_EQ(d1.total(), 5u);
    EXPECT_EQ(d2.total(), 5u);
    EXPECT_EQ(r.size(), cv::Size(3, 3));
    ASSERT_EQ(t.total(), 3u);
    EXPECT_NEAR(cv::norm(t), printed_baseline_mm, 0.01);
    EXPECT_GT(m1.at<double>(0, 0), 400.0);
    EXPECT_LT(m1.at<double>(0, 0), 700.0);
}

TEST_F(CalibrateCommand, RefusesToOverwriteWithoutForce) {
    const fs::path out = tmp_ / "calib.yml";
    {
        std::FILE* f = std::fopen(out.c_str(), "w");
        ASSERT_NE(f, nullptr);
        std::fputs("keep me\n", f);
        std::fclose(f);
    }
    const ProgramRun refused = run_skincap(sample_args(out));
    EXPECT_NE(refused.exit_code, 0);
    EXPECT_NE(refused.output.find("refusing to overwrite"), std::string::npos) << refused.output;
    EXPECT_EQ(fs::file_size(out), 8u);

    const ProgramRun forced = run_skincap(sample_args(out) + " --force");
    ASSERT_EQ(forced.exit_code, 0) << forced.output;
    EXPECT_TRUE(skincap::core::read_calibration(out).ok());
}

TEST_F(CalibrateCommand, RejectsPairWithoutBoardByFileName) {
    // Four pairs; the fourth right view is a blank image.
    const fs::path l = tmp_ / "l", r = tmp_ / "r";
    fs::create_directories(l);
    fs::create_directories(r);
    for (const char* id : {"01", "02", "03", "04"}) {
        fs::copy_file(kDir / (std::string("left") + id + ".jpg"),
                      l / (std::string("left") + id + ".jpg"));
        if (std::string(id) != "04")
            fs::copy_file(kDir / (std::string("right") + id + ".jpg"),
                          r / (std::string("right") + id + ".jpg"));
    }
    ASSERT_TRUE(
        cv::imwrite((r / "right04.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(200))));
    const ProgramRun run =
        run_skincap("calibrate --left " + quoted(l / "left*") + " --right " + quoted(r / "right*") +
                    " --board 9x6 --square 25 --out " + quoted(tmp_ / "calib.yml"));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("pair 4/4 left04.jpg right04.png: board not found in right04.png: "
                              "pair rejected"),
              std::string::npos)
        << run.output;
    EXPECT_NE(run.output.find("(3 of 4 pairs used)"), std::string::npos) << run.output;
}

TEST_F(CalibrateCommand, BadInputExitsNonZeroWithMessage) {
    const fs::path out = tmp_ / "calib.yml";
    const std::string left = quoted(kDir / "left*.jpg"), right = quoted(kDir / "right*.jpg");
    struct Case {
        std::string args, message;
    };
    const Case cases[] = {
        {"calibrate --left " + left + " --right " + right + " --board 9 --square 25 --out " +
             quoted(out),
         "must be WxH inner corners"},
        {"calibrate --left " + left + " --right " + right + " --board 9x6 --square 0 --out " +
             quoted(out),
         "--square: must be a number > 0 [mm], got '0'"},
        {"calibrate --left " + quoted(kDir / "nothing*.jpg") + " --right " + right +
             " --board 9x6 --square 25 --out " + quoted(out),
         "no files match --left"},
        {"calibrate --left " + quoted(kDir / "left0*.jpg") + " --right " + right +
             " --board 9x6 --square 25 --out " + quoted(out),
         "--left matches 9 files but --right matches 13"},
        {"calibrate --left " + quoted(kDir / "left0[12].jpg") + " --right " +
             quoted(kDir / "right0[12].jpg") + " --board 9x6 --square 25 --out " + quoted(out),
         "only 2 of 2 pairs show the board in both views (3 needed)"},
        {"calibrate --left " + left + " --right " + quoted(tmp_ / "absent" / "right*.jpg") +
             " --board 9x6 --square 25 --out " + quoted(out),
         "no files match --right"},
        {"calibrate --left " + left + " --right " + right + " --board 9x6 --square 25",
         "--out is required"},
        {"calibrate --left " + left + " --right " + right + " --board 9x6 --square 25 --out " +
             quoted(tmp_ / "absent" / "calib.yml"),
         "does not exist"},
    };
    for (const Case& c : cases) {
        const ProgramRun run = run_skincap(c.args);
        EXPECT_NE(run.exit_code, 0) << c.args << "\n" << run.output;
        EXPECT_NE(run.output.find(c.message), std::string::npos) << c.args << "\n" << run.output;
    }
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(CalibrateCommand, UnreadableImageAndSizeMismatchExitNonZero) {
    const fs::path l = tmp_ / "l", r = tmp_ / "r";
    fs::create_directories(l);
    fs::create_directories(r);
    for (const char* id : {"01", "02", "03"}) {
        fs::copy_file(kDir / (std::string("left") + id + ".jpg"),
                      l / (std::string("left") + id + ".jpg"));
        fs::copy_file(kDir / (std::string("right") + id + ".jpg"),
                      r / (std::string("right") + id + ".jpg"));
    }
    // A fourth right "image" that is text.
    fs::copy_file(kDir / "left01.jpg", l / "left04.jpg");
    fs::copy_file(kDir / "README.md", r / "right04.jpg");
    const std::string base = " --board 9x6 --square 25 --out " + quoted(tmp_ / "calib.yml");
    ProgramRun run = run_skincap("calibrate --left " + quoted(l / "left*") + " --right " +
                                 quoted(r / "right*") + base);
    EXPECT_NE(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("cannot read image " + (r / "right04.jpg").string()),
              std::string::npos)
        << run.output;

    // Now a half-size fourth right image.
    fs::remove(r / "right04.jpg");
    cv::Mat small;
    cv::resize(cv::imread((kDir / "right04.jpg").string(), cv::IMREAD_GRAYSCALE), small,
               cv::Size(320, 240));
    ASSERT_TRUE(cv::imwrite((r / "right04.png").string(), small));
    run = run_skincap("calibrate --left " + quoted(l / "left*") + " --right " +
                      quoted(r / "right*") + base);
    EXPECT_NE(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("image size mismatch: right04.png is 320x240"), std::string::npos)
        << run.output;
    EXPECT_FALSE(fs::exists(tmp_ / "calib.yml"));
}

}  // namespace
