// SPDX-License-Identifier: Apache-2.0
// X-corner detector, accuracy suites (labelled heavy: they render many supersampled boards and
// run OpenCV's board finder and camera calibration, minutes under qemu): recall, false positives
// and sub-pixel error on synthetic boards with known corners; orientation and polarity; OpenCV's
// sample chessboard photos.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "skincap/core/track/xcorner.hpp"
#include "xcorner_test_support.hpp"

namespace skincap::core {
namespace {

using namespace xtest;  // NOLINT(google-build-using-namespace)

struct Scenario {
    const char* name;
    double square_px, roll_deg, tilt_deg, blur, noise;
    int ring_radius;
    double max_mean_err;
    double contrast = 190;  // light - dark [grey levels]
};

void PrintTo(const Scenario& s, std::ostream* os) {
    *os << s.name;
}

class Synthetic : public ::testing::TestWithParam<Scenario> {};

TEST_P(Synthetic, RecallPrecisionAccuracy) {
    const Scenario sc = GetParam();
    const cv::Size size(640, 480);
    Board b;
    b.nx = static_cast<int>(std::ceil(900 / sc.square_px));
    b.ny = static_cast<int>(std::ceil(700 / sc.square_px));
    b.H = board_homography(size, b.nx, b.ny, sc.square_px, sc.roll_deg, sc.tilt_deg);
    b.dark = 125 - sc.contrast / 2;
    b.light = 125 + sc.contrast / 2;
    const cv::Mat img = finish(render_board(size, b), sc.blur, sc.noise, 1234);
    XCornerParams p;
    p.ring_radius_px = sc.ring_radius;
    std::vector<XCorner> det;
    ASSERT_TRUE(detect_xcorners(img, p, det).ok());
    const int border = std::max(p.ring_radius_px == 10 ? 18 : 11, p.refine_radius_px + 8);
    // Corners within the detector's border band are legitimately absent: recall counts corners
    // clear of it; a false positive is a detection near no corner of the board at all.
    const Truth t = interior_corners(b, size, border + 2.0);
    const Score s = score(t, det);
    std::printf("[%s] truth %d found %d (recall %.2f%%) false+ %d  err mean %.4f max %.4f px\n",
                sc.name, s.truth, s.found, 100.0 * s.found / std::max(1, s.truth), s.false_pos,
                s.mean_err, s.max_err);
    {  // what went wrong, if anything
        for (size_t k = 0; k < t.corners.size(); ++k) {
            if (s.match[k] >= 0)
                continue;
            std::vector<XCornerFix> fx;
            (void)refine_xcorners(img, {cv::Point2f(t.corners[k])}, 2, fx, p);
            std::printf("  miss (%.2f, %.2f) ij (%d,%d): %s resp %d\n", t.corners[k].x,
                        t.corners[k].y, t.ij[k].x, t.ij[k].y, xcorner_reject_name(fx[0].reason),
                        fx[0].corner.response);
        }
        for (size_t i = 0; i < det.size(); ++i)
            if (s.is_false[i])
                std::printf("  false+ (%.2f, %.2f) resp %d contrast %d\n", det[i].position_px.x,
                            det[i].position_px.y, det[i].response, det[i].contrast);
    }
    ASSERT_GT(s.truth, 100);
    EXPECT_GE(s.found, 0.99 * s.truth);
    EXPECT_EQ(s.false_pos, 0);
    EXPECT_LT(s.mean_err, sc.max_mean_err);
    EXPECT_LT(s.max_err, 4 * sc.max_mean_err);
}

INSTANTIATE_TEST_SUITE_P(
    XCorner, Synthetic,
    ::testing::Values(Scenario{"axis_aligned", 30, 0, 0, 0, 0, 5, 0.05},
                      Scenario{"rotated_17", 24, 17, 0, 0, 0, 5, 0.05},
                      Scenario{"rotated_40_noise2", 28, 40, 0, 0, 2, 5, 0.1},
                      Scenario{"blur1.2_noise2", 30, 10, 0, 1.2, 2, 5, 0.1},
                      Scenario{"tilt55_noise2", 34, 20, 55, 0.7, 2, 5, 0.1},
                      Scenario{"grazing70_noise2", 44, 25, 70, 0.7, 2, 5, 0.1},
                      Scenario{"r10_blur2.5_noise2", 48, 12, 20, 2.5, 2, 10, 0.1},
                      Scenario{"low_contrast50_noise2", 30, 28, 35, 0.8, 2, 5, 0.1, 50}),
    [](const ::testing::TestParamInfo<Scenario>& i) {
        std::string n = i.param.name;
        for (char& c : n)
            if (!std::isalnum(static_cast<unsigned char>(c)))
                c = '_';
        return n;
    });

// ---------------------------------------------------------------------------------------------
// Orientation and polarity against the board's own line directions.
TEST(XCorner, OrientationAndPolarity) {
    const cv::Size size(640, 480);
    Board b;
    b.nx = 30;
    b.ny = 24;
    b.H = board_homography(size, b.nx, b.ny, 30, 20, 25);
    const cv::Mat img = finish(render_board(size, b), 0.7, 2, 99);
    std::vector<XCorner> det;
    ASSERT_TRUE(detect_xcorners(img, XCornerParams{}, det).ok());
    const Truth t = interior_corners(b, size, 16);
    const Score s = score(t, det);
    ASSERT_GE(s.found, 0.99 * s.truth);
    auto line_angle = [](cv::Point2d d) {  // [0, 180) deg
        double a = std::atan2(d.y, d.x) * 180.0 / CV_PI;
        while (a < 0)
            a += 180;
        while (a >= 180)
            a -= 180;
        return a;
    };
    auto diff180 = [](double a, double b) {
        double d = std::fabs(a - b);
        return std::min(d, 180 - d);
    };
    double max_err = 0, sum_err = 0;
    int n = 0, pol_even = 0, pol_odd = 0;
    for (size_t k = 0; k < t.corners.size(); ++k) {
        if (s.match[k] < 0)
            continue;
        const XCorner& c = det[s.match[k]];
        const cv::Point2i ij = t.ij[k];
        const double au = line_angle(apply(b.H, ij.x + 0.1, ij.y) - apply(b.H, ij.x - 0.1, ij.y));
        const double av = line_angle(apply(b.H, ij.x, ij.y + 0.1) - apply(b.H, ij.x, ij.y - 0.1));
        const double a0 = c.axis_angle[0] * 360.0 / kBinaryAngleTurn;
        const double a1 = c.axis_angle[1] * 360.0 / kBinaryAngleTurn;
        const double e = std::min(std::max(diff180(a0, au), diff180(a1, av)),
                                  std::max(diff180(a0, av), diff180(a1, au)));
        max_err = std::max(max_err, e);
        sum_err += e;
        ++n;
        // Squares (i, j) with i + j even are light: which diagonal is dark alternates with i + j.
        const bool even = ((ij.x + ij.y) & 1) == 0;
        (even ? pol_even : pol_odd) += c.polarity;
        EXPECT_TRUE(c.polarity == 1 || c.polarity == -1);
    }
    std::printf("axis angle error mean %.2f max %.2f deg over %d corners; polarity sums %d / %d\n",
                sum_err / n, max_err, n, pol_even, pol_odd);
    EXPECT_LT(sum_err / n, 2.0);
    EXPECT_LT(max_err, 6.0);
    // All corners of one parity share a polarity, the other parity has the other one.
    EXPECT_EQ(std::abs(pol_even) + std::abs(pol_odd), n);
    EXPECT_EQ(pol_even > 0, pol_odd < 0);
}

// ---------------------------------------------------------------------------------------------
// OpenCV's sample chessboard photos. Wherever findChessboardCorners finds the 9x6 board, all 54
// corners must be among our detections. Reference positions: cornerSubPix with an 11x11 window
// (winSize 5,5; like our 9x9 symmetry window) and with the 23x23 window of OpenCV's stereo_calib
// sample (winSize 11,11), which reaches past the board's edge on its narrow, foreshortened outer
// rows and is pulled off by pixels there. As a measure independent of either, each set calibrates
// the camera (13 views per side): the corners of a flat grid reproject the better, the more
// accurate they are.
TEST(XCorner, OpenCvSampleImages) {
    const std::string dir = SKINCAP_SHARED_DIR "/data/opencv-stereo-chessboard/";
    if (!std::filesystem::exists(dir + "left01.jpg"))
        GTEST_SKIP() << "no sample images at " << dir;
    std::vector<cv::Point3f> grid;
    for (int j = 0; j < 6; ++j)
        for (int i = 0; i < 9; ++i)
            grid.emplace_back(static_cast<float>(i), static_cast<float>(j), 0.f);
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
    int boards = 0, n = 0, within03 = 0, extra_total = 0;
    double sum5 = 0, max5 = 0, sum11 = 0, max11 = 0;
    for (const char* side : {"left", "right"}) {
        std::vector<std::vector<cv::Point2f>> ours, cv5, cv11;
        for (int i = 1; i <= 14; ++i) {
            if (i == 10)
                continue;
            char name[32];
            std::snprintf(name, sizeof name, "%s%02d.jpg", side, i);
            const cv::Mat img = cv::imread(dir + name, cv::IMREAD_GRAYSCALE);
            ASSERT_FALSE(img.empty()) << name;
            std::vector<cv::Point2f> found;
            if (!cv::findChessboardCorners(
                    img, cv::Size(9, 6), found,
                    cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
                continue;
            ++boards;
            std::vector<cv::Point2f> r5 = found, r11 = found;
            cv::cornerSubPix(img, r5, cv::Size(5, 5), cv::Size(-1, -1), crit);
            cv::cornerSubPix(img, r11, cv::Size(11, 11), cv::Size(-1, -1), crit);
            std::vector<XCorner> det, dense;
            ASSERT_TRUE(detect_xcorners(img, XCornerParams{}, det).ok());
            XCornerParams dp;
            dp.dense_response = true;
            ASSERT_TRUE(detect_xcorners(img, dp, dense).ok());
            ASSERT_EQ(det.size(), dense.size()) << name << ": sparse and dense response differ";
            for (size_t k = 0; k < det.size(); ++k)
                EXPECT_TRUE(det[k].x_q8 == dense[k].x_q8 && det[k].y_q8 == dense[k].y_q8) << name;
            std::vector<bool> on_board(det.size(), false);
            std::vector<cv::Point2f> mine;
            for (size_t k = 0; k < r5.size(); ++k) {
                double d = 0;
                const int m = nearest(det, r5[k], 1.0, &d);
                EXPECT_GE(m, 0) << name << " corner " << r5[k] << " not detected";
                if (m < 0)
                    continue;
                on_board[m] = true;
                mine.push_back(det[m].position_px);
                const double d11 = cv::norm(det[m].position_px - r11[k]);
                ++n;
                within03 += d < 0.3 ? 1 : 0;
                sum5 += d;
                max5 = std::max(max5, d);
                sum11 += d11;
                max11 = std::max(max11, d11);
            }
            for (size_t k = 0; k < det.size(); ++k)
                if (!on_board[k]) {
                    ++extra_total;
                    std::printf(
                        "  %s: detection off the board at (%.2f, %.2f), response %d, "
                        "contrast %d\n",
                        name, det[k].position_px.x, det[k].position_px.y, det[k].response,
                        det[k].contrast);
                }
            if (mine.size() == r5.size()) {
                ours.push_back(mine);
                cv5.push_back(r5);
                cv11.push_back(r11);
            }
        }
        const std::vector<std::vector<cv::Point3f>> objects(ours.size(), grid);
        auto rms = [&](const std::vector<std::vector<cv::Point2f>>& pts) {
            cv::Mat K, dist;
            std::vector<cv::Mat> rv, tv;
            return cv::calibrateCamera(objects, pts, cv::Size(640, 480), K, dist, rv, tv);
        };
        const double e_ours = rms(ours), e5 = rms(cv5), e11 = rms(cv11);
        std::printf(
            "%s camera calibrated from %zu views: reprojection RMS ours %.4f px, "
            "cornerSubPix 11x11 %.4f px, 23x23 %.4f px\n",
            side, ours.size(), e_ours, e5, e11);
        EXPECT_LT(e_ours, e5);
        EXPECT_LT(e_ours, e11);
    }
    std::printf(
        "sample images: %d boards, %d corners all detected; vs cornerSubPix 11x11: mean "
        "%.4f max %.4f px, %.1f%% within 0.3 px; vs 23x23: mean %.4f max %.4f px; %d "
        "detections off the board\n",
        boards, n, sum5 / n, max5, 100.0 * within03 / n, sum11 / n, max11, extra_total);
    EXPECT_GT(boards, 20);
    EXPECT_LT(sum5 / n, 0.15);
    EXPECT_LT(max5, 0.5);
    EXPECT_GE(within03, 0.97 * n);
    EXPECT_LE(extra_total, 10);
}

}  // namespace
}  // namespace skincap::core
