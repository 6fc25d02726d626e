// SPDX-License-Identifier: Apache-2.0
// Stereo calibration on OpenCV's sample chessboard pairs (13 pairs, 640x480, 9x6 inner corners).
// Bounds were measured on the host: stereo RMS 0.215 px, per camera 0.195 / 0.207 px, per pair
// 0.188..0.302 px, baseline 83.2 mm at 25 mm squares; OpenCV's stereo_calib sample gets 0.63 px.
#include "skincap/core/track/stereo_calibration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace skincap::core {
namespace {

const std::filesystem::path kDir = SKINCAP_SHARED_DIR "/data/opencv-stereo-chessboard";
const cv::Size kBoard(9, 6);
constexpr double kSquareMm = 25.0;

// The sample's pairs (upstream has no 10), in stereo_calib.xml's order.
std::vector<std::string> sample_ids() {
    return {"01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"};
}

class StereoCalibrationTest : public ::testing::Test {
  protected:
    // Loading and detection once for the suite: detection is the slow part under emulation.
    static void SetUpTestSuite() {
        if (!std::filesystem::is_directory(kDir))
            return;
        for (const std::string& id : sample_ids()) {
            auto pair =
                load_image_pair(kDir / ("left" + id + ".jpg"), kDir / ("right" + id + ".jpg"));
            ASSERT_TRUE(pair.ok()) << pair.error().message;
            auto pc = find_pair_corners(*pair, kBoard);
            ASSERT_TRUE(pc.ok()) << pc.error().message;
            images_.push_back(*pair);
            corners_.push_back(*pc);
        }
    }

    void SetUp() override {
        if (!std::filesystem::is_directory(kDir))
            GTEST_SKIP() << "sample pairs absent: " << kDir;
        ASSERT_EQ(images_.size(), sample_ids().size());
    }

    static inline std::vector<StereoImagePair> images_;
    static inline std::vector<PairCorners> corners_;
};

void expect_rotation(const cv::Matx33d& r) {
    const cv::Matx33d should_be_eye = r.t() * r;
    EXPECT_LT(cv::norm(should_be_eye - cv::Matx33d::eye(), cv::NORM_INF), 1e-9);
    EXPECT_NEAR(cv::determinant(r), 1.0, 1e-9);
}

TEST_F(StereoCalibrationTest, FindsTheBoardInEveryView) {
    for (const PairCorners& pc : corners_) {
        EXPECT_TRUE(pc.found_left) << pc.left_name;
        EXPECT_TRUE(pc.found_right) << pc.right_name;
        EXPECT_EQ(pc.left_px.size(), 54u);
        EXPECT_EQ(pc.left_size_px, cv::Size(640, 480));
    }
}

TEST_F(StereoCalibrationTest, CalibratesTheSamplePairsBelowOpenCvSampleRms) {
    auto r = calibrate_stereo_from_corners(corners_, kBoard, kSquareMm);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const StereoCalibrationReport& rep = r->report;
    EXPECT_LT(rep.stereo_rms_px, 0.3);
    EXPECT_LT(rep.stereo_rms_px, 0.63);  // OpenCV's stereo_calib sample on the same pairs
    EXPECT_GT(rep.stereo_rms_px, 0.05);  // sub-pixel corners from JPEGs: far below is suspicious
    EXPECT_LT(rep.left_rms_px, 0.3);
    EXPECT_LT(rep.right_rms_px, 0.3);
    EXPECT_TRUE(rep.rejected.empty());
    ASSERT_EQ(rep.pairs.size(), 13u);

    // The per-pair figures are the stereo objective split by pair: their quadratic mean is the
    // stereo RMS (every pair has the same number of points).
    double sum_sq = 0.0;
    for (const PairReport& p : rep.pairs) {
        EXPECT_GT(p.rms_px, 0.0) << p.left_name;
        EXPECT_LT(p.rms_px, 0.4) << p.left_name;
        sum_sq += p.rms_px * p.rms_px;
    }
    EXPECT_NEAR(std::sqrt(sum_sq / 13.0), rep.stereo_rms_px, 1e-3);
    EXPECT_EQ(rep.pairs[9].left_name, "left11.jpg");
    EXPECT_EQ(rep.pairs[9].index, 9u);

    const StereoCalibration& c = r->calib;
    EXPECT_EQ(c.image_size, cv::Size(640, 480));
    expect_rotation(c.R);
    // Cameras side by side, right camera along +x of the left: T = -R c_right, T_x < 0.
    const double baseline_mm = cv::norm(c.T_mm);
    EXPECT_GT(baseline_mm, 70.0);
    EXPECT_LT(baseline_mm, 100.0);
    EXPECT_LT(c.T_mm[0], -0.95 * baseline_mm);
    // Intrinsics of a VGA camera: focal length a few hundred px, principal point near the centre.
    for (int v = 0; v < 2; ++v) {
        const cv::Matx33d& m = c.intrinsics(v);
        EXPECT_GT(m(0, 0), 400.0);
        EXPECT_LT(m(0, 0), 700.0);
        EXPECT_NEAR(m(0, 2), 320.0, 40.0);
        EXPECT_NEAR(m(1, 2), 240.0, 40.0);
        EXPECT_EQ(c.distortion(v).type(), CV_64F);
        EXPECT_EQ(c.distortion(v).rows, 1);
        EXPECT_EQ(c.distortion(v).cols, 5);
    }
}

TEST_F(StereoCalibrationTest, TranslationScalesWithSquareSize) {
    auto mm25 = calibrate_stereo_from_corners(corners_, kBoard, 25.0);
    auto unit = calibrate_stereo_from_corners(corners_, kBoard, 1.0);
    ASSERT_TRUE(mm25.ok() && unit.ok());
    EXPECT_NEAR(cv::norm(mm25->calib.T_mm) / 25.0, cv::norm(unit->calib.T_mm), 1e-3);
    EXPECT_NEAR(mm25->report.stereo_rms_px, unit->report.stereo_rms_px, 1e-4);
}

TEST_F(StereoCalibrationTest, FixedIntrinsicsKeepPerCameraCalibration) {
    StereoCalibrationOptions fixed;
    fixed.refine_intrinsics = false;
    auto r = calibrate_stereo_from_corners(corners_, kBoard, kSquareMm, fixed);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_LT(r->report.stereo_rms_px, 0.3);
    expect_rotation(r->calib.R);
}

TEST_F(StereoCalibrationTest, RejectsPairWithoutBoardByName) {
    std::vector<StereoImagePair> pairs = images_;
    pairs[2].right = cv::Mat(480, 640, CV_8UC1, cv::Scalar(128));
    pairs[2].right_name = "blank.png";
    std::vector<std::size_t> progress;
    auto r = calibrate_stereo(pairs, kBoard, kSquareMm, {},
                              [&](std::size_t i, const PairCorners&) { progress.push_back(i); });
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(progress.size(), 13u);
    ASSERT_EQ(r->report.rejected.size(), 1u);
    const RejectedPair& rej = r->report.rejected[0];
    EXPECT_EQ(rej.index, 2u);
    EXPECT_EQ(rej.left_name, "left03.jpg");
    EXPECT_EQ(rej.right_name, "blank.png");
    EXPECT_EQ(rej.reason, "board not found in blank.png");
    EXPECT_EQ(r->report.pairs.size(), 12u);
    EXPECT_LT(r->report.stereo_rms_px, 0.3);
}

TEST_F(StereoCalibrationTest, FewerThanThreeUsablePairsIsAnError) {
    std::vector<PairCorners> two(corners_.begin(), corners_.begin() + 2);
    auto r = calibrate_stereo_from_corners(two, kBoard, kSquareMm);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::invalid_argument);
    EXPECT_NE(r.error().message.find("only 2 of 2 pairs"), std::string::npos) << r.error().message;

    // Three pairs given, one without the board in either view: two usable.
    std::vector<PairCorners> three(corners_.begin(), corners_.begin() + 3);
    three[1].found_left = three[1].found_right = false;
    three[1].left_px.clear();
    three[1].right_px.clear();
    r = calibrate_stereo_from_corners(three, kBoard, kSquareMm);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("only 2 of 3 pairs"), std::string::npos) << r.error().message;
}

TEST_F(StereoCalibrationTest, MismatchedImageSizesAreAnError) {
    std::vector<StereoImagePair> pairs(images_.begin(), images_.begin() + 4);
    cv::Mat small;  // a new buffer: the images share pixels with the suite's copies
    cv::resize(pairs[3].right, small, cv::Size(320, 240));
    pairs[3].right = small;
    auto r = calibrate_stereo(pairs, kBoard, kSquareMm);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::invalid_argument);
    EXPECT_NE(r.error().message.find("right04.jpg is 320x240"), std::string::npos)
        << r.error().message;
}

TEST_F(StereoCalibrationTest, PairRmsOfHeldOutPair) {
    // Calibrate without the last pair, then measure it: close to the in-sample figures.
    std::vector<PairCorners> rest(corners_.begin(), corners_.end() - 1);
    auto r = calibrate_stereo_from_corners(rest, kBoard, kSquareMm);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto e = stereo_pair_rms_px(r->calib, corners_.back(), kBoard, kSquareMm);
    ASSERT_TRUE(e.ok()) << e.error().message;
    EXPECT_GT(*e, 0.0);
    EXPECT_LT(*e, 0.4);
}

TEST(StereoCalibrationInput, BadArgumentsAreErrors) {
    const std::vector<PairCorners> none;
    EXPECT_EQ(calibrate_stereo_from_corners(none, kBoard, kSquareMm).error().code,
              Errc::invalid_argument);
    PairCorners pc;
    pc.left_size_px = pc.right_size_px = cv::Size(640, 480);
    const std::vector<PairCorners> one{pc};
    EXPECT_EQ(calibrate_stereo_from_corners(one, kBoard, 0.0).error().code, Errc::invalid_argument);
    EXPECT_EQ(calibrate_stereo_from_corners(one, kBoard, std::nan("")).error().code,
              Errc::invalid_argument);
    EXPECT_EQ(calibrate_stereo_from_corners(one, cv::Size(9, 1), kSquareMm).error().code,
              Errc::invalid_argument);

    StereoImagePair empty;
    empty.left_name = "l.png";
    empty.right = cv::Mat(480, 640, CV_8UC1, cv::Scalar(0));
    auto r = find_pair_corners(empty, kBoard);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("l.png is empty"), std::string::npos) << r.error().message;

    StereoImagePair wide;
    wide.left = cv::Mat(480, 640, CV_16UC1, cv::Scalar(0));
    wide.right = wide.left;
    EXPECT_EQ(find_pair_corners(wide, kBoard).error().code, Errc::invalid_argument);
}

TEST(StereoCalibrationInput, UnreadableImagesAreErrorsNamingTheFile) {
    auto missing = load_image_pair("/nonexistent/left01.jpg", "/nonexistent/right01.jpg");
    ASSERT_FALSE(missing.ok());
    EXPECT_EQ(missing.error().code, Errc::not_found);
    EXPECT_NE(missing.error().message.find("/nonexistent/left01.jpg"), std::string::npos);

    if (!std::filesystem::is_directory(kDir))
        GTEST_SKIP() << "sample pairs absent: " << kDir;
    // A text file is no image.
    auto text = load_image_pair(kDir / "left01.jpg", kDir / "README.md");
    ASSERT_FALSE(text.ok());
    EXPECT_EQ(text.error().code, Errc::io_error);
    EXPECT_NE(text.error().message.find("README.md"), std::string::npos) << text.error().message;
}

}  // namespace
}  // namespace skincap::core
