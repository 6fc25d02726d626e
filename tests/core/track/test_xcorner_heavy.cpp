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
// One of OpenCV's sample chessboard photos (side "left" or "right", i in 1..14), grey (empty if it
// cannot be read), and whether findChessboardCorners finds the 9x6 board on it (its corners).
cv::Mat sample_photo(const char* side, int i, std::string& name, std::vector<cv::Point2f>& board,
                     bool& on_photo) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%s%02d.jpg", side, i);
    name = buf;
    cv::Mat img = cv::imread(SKINCAP_SHARED_DIR "/data/opencv-stereo-chessboard/" + name,
                             cv::IMREAD_GRAYSCALE);
    board.clear();
    on_photo = !img.empty() && cv::findChessboardCorners(
                                   img, cv::Size(9, 6), board,
                                   cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    return img;
}

// ---------------------------------------------------------------------------------------------
// The border search on real photographs: each board corner of OpenCV's samples, refined in a view
// of the photo cut so that the corner lies 6-11 px from that view's edge (each of the four edges;
// the view is part of a larger buffer, as a camera buffer's half would be), is found where the
// whole photo puts it. The pixels beyond the cut exist in memory and must not be read.
TEST(XCorner, BorderSearchOnOpenCvSampleImages) {
    const std::string dir = SKINCAP_SHARED_DIR "/data/opencv-stereo-chessboard/";
    if (!std::filesystem::exists(dir + "left01.jpg"))
        GTEST_SKIP() << "no sample images at " << dir;
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
    int n = 0, found = 0;
    double sum = 0, mx = 0;
    for (const char* side : {"left", "right"}) {
        for (int i = 1; i <= 14; ++i) {
            if (i == 10)
                continue;
            std::string name;
            std::vector<cv::Point2f> corners;
            bool on_photo = false;
            const cv::Mat img = sample_photo(side, i, name, corners, on_photo);
            ASSERT_FALSE(img.empty()) << name;
            if (!on_photo)
                continue;
            cv::cornerSubPix(img, corners, cv::Size(5, 5), cv::Size(-1, -1), crit);
            std::vector<XCornerFix> whole, cut;
            cv::Mat buffer(img.size(), CV_8UC1);
            ASSERT_TRUE(refine_xcorners(img, corners, 2, whole).ok());
            for (size_t k = 0; k < corners.size(); ++k) {
                if (!whole[k].found)
                    continue;
                const cv::Point2f c = whole[k].corner.position_px;
                for (int edge = 0; edge < 4; ++edge) {
                    const int d = 6 + static_cast<int>((k + edge) % 6);  // 6..11 px
                    const int cx = static_cast<int>(std::floor(c.x));
                    const int cy = static_cast<int>(std::floor(c.y));
                    cv::Rect r(0, 0, img.cols, img.rows);
                    if (edge == 0)
                        r.x = cx - d, r.width = img.cols - r.x;
                    else if (edge == 1)
                        r.width = cx + 1 + d;
                    else if (edge == 2)
                        r.y = cy - d, r.height = img.rows - r.y;
                    else
                        r.height = cy + 1 + d;
                    if ((r & cv::Rect(0, 0, img.cols, img.rows)) != r)
                        continue;
                    // The view shares a buffer whose pixels beyond it are flat grey: read,
                    // they would cut the corner's squares off at the edge.
                    buffer.setTo(cv::Scalar(128));
                    img(r).copyTo(buffer(r));
                    const cv::Mat view = buffer(r);
                    const cv::Point2f at = corners[k] - cv::Point2f(float(r.x), float(r.y));
                    ASSERT_TRUE(refine_xcorners(view, {at}, 2, cut).ok());
                    ++n;
                    if (!cut[0].found)
                        continue;
                    ++found;
                    const double e = cv::norm(cut[0].corner.position_px +
                                              cv::Point2f(float(r.x), float(r.y)) - c);
                    sum += e;
                    mx = std::max(mx, e);
                }
            }
        }
    }
    std::printf(
        "border search on the sample photos: %d of %d corner views found 6-11 px from the "
        "edge, offset from the whole photo's fix mean %.4f max %.4f px\n",
        found, n, sum / std::max(1, found), mx);
    ASSERT_GE(n, 1000);
    EXPECT_GE(found, n * 97 / 100);
    EXPECT_LT(sum / std::max(1, found), 0.01);
    EXPECT_LT(mx, 0.05);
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
            std::string name;
            std::vector<cv::Point2f> found;
            bool on_photo = false;
            const cv::Mat img = sample_photo(side, i, name, found, on_photo);
            ASSERT_FALSE(img.empty()) << name;
            if (!on_photo)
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
                        name.c_str(), det[k].position_px.x, det[k].position_px.y, det[k].response,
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

// ---------------------------------------------------------------------------------------------
// Foreshortened squares (grazing views): short_px x long_px, several rotations and sub-pixel
// offsets, anti-aliased (16 x 16 supersampling), Gaussian blur 0.7 px, noise sigma 2.
struct ForeStats {
    int truth = 0, found = 0, false_pos = 0;
    double sum_sq = 0;
    int r_truth = 0, r_found = 0;  // refine_xcorners from predictions +-1.5 px, search 2
    double r_sum_sq = 0;
    double rate() const { return truth ? static_cast<double>(found) / truth : 0; }
    double rmse() const { return found ? std::sqrt(sum_sq / found) : 0; }
    double r_rate() const { return r_truth ? static_cast<double>(r_found) / r_truth : 0; }
    double r_rmse() const { return r_found ? std::sqrt(r_sum_sq / r_found) : 0; }
};

struct ForeImage {
    cv::Mat img;
    Truth truth;
};

std::vector<ForeImage> foreshortened_images(double short_px, double long_px,
                                            const std::vector<double>& rots, double skew = 0,
                                            double blur = 0.7, double contrast = 190) {
    const cv::Size size(320, 240);
    const double offs[][2] = {{0, 0}, {0.25, 0.5}, {0.625, 0.125}};
    std::vector<ForeImage> out;
    uint64_t seed = 500 + static_cast<uint64_t>(short_px * 16);
    for (double rot : rots)
        for (const auto& o : offs) {
            const Board b = foreshortened_board(size, short_px, long_px, rot, o[0], o[1], skew);
            Board bc = b;
            bc.dark = 125 - contrast / 2;
            bc.light = 125 + contrast / 2;
            ForeImage fi;
            fi.img = finish(render_board(size, bc, 16), blur, 2.0, seed++);
            fi.truth = interior_corners(b, size, 16);
            out.push_back(fi);
        }
    return out;
}

ForeStats measure(const std::vector<ForeImage>& images, const XCornerParams& p) {
    ForeStats st;
    uint64_t s = 17;
    for (const ForeImage& fi : images) {
        std::vector<XCorner> det;
        EXPECT_TRUE(detect_xcorners(fi.img, p, det).ok());
        const Score sc = score(fi.truth, det, 1.5);
        st.truth += sc.truth;
        st.found += sc.found;
        st.false_pos += sc.false_pos;
        for (size_t k = 0; k < fi.truth.corners.size(); ++k)
            if (sc.match[k] >= 0) {
                const cv::Point2d d =
                    cv::Point2d(det[sc.match[k]].position_px) - fi.truth.corners[k];
                st.sum_sq += d.dot(d);
            }
        std::vector<cv::Point2f> pred;
        for (const cv::Point2d& q : fi.truth.corners)
            pred.emplace_back(static_cast<float>(q.x + 3 * uniform01(s) - 1.5),
                              static_cast<float>(q.y + 3 * uniform01(s) - 1.5));
        std::vector<XCornerFix> fx;
        EXPECT_TRUE(refine_xcorners(fi.img, pred, 2, fx, p).ok());
        for (size_t k = 0; k < fx.size(); ++k) {
            ++st.r_truth;
            if (!fx[k].found)
                continue;
            const cv::Point2d d = cv::Point2d(fx[k].corner.position_px) - fi.truth.corners[k];
            if (d.dot(d) < 1.5 * 1.5) {
                ++st.r_found;
                st.r_sum_sq += d.dot(d);
            }
        }
    }
    return st;
}

void print_stats(const char* what, const ForeStats& st) {
    std::printf(
        "    %-7s detect %6.2f%% (%4d/%4d) RMSE %.4f px, false+ %d | refine %6.2f%% RMSE %.4f px\n",
        what, 100 * st.rate(), st.found, st.truth, st.rmse(), st.false_pos, 100 * st.r_rate(),
        st.r_rmse());
}

double width_of(double short_px, double skew) {
    return square_width_px(foreshortened_board(cv::Size(320, 240), short_px, 24, 0, 0, 0, skew), 3,
                           3);
}

// Ring radius 3 on squares foreshortened to 8, 10 and 12 px (x 24 px), as rectangles (skew 0) and
// parallelograms (skew 30: widths 9.1, 11.2, 13.3 px, sector angles down to ~50 deg), six
// rotations, three sub-pixel offsets. Measured (x86-64): radius 3 detects 98.9-100% with RMSE
// 0.016-0.023 px, no false positives; radius 5 detects 100% here too (RMSE 0.013-0.017 px): the
// 8-12 px regime is not where radius 5 breaks on these clean synthetic boards. It breaks below
// ~7.5 px (6 and 7 px squares below: 0-27% for radius 5, 93-100% for radius 3).
TEST(XCornerForeshortened, SmallRingOnGrazingSquares) {
    const std::vector<double> rots = {0, 20, 45, 70, 105, 135};
    const XCornerParams p3 = xcorner_params_for_ring_radius(3);
    const XCornerParams p5;
    for (double skew : {0.0, 30.0}) {
        for (double sh : {6.0, 7.0, 8.0, 10.0, 12.0}) {
            const auto images = foreshortened_images(sh, 24, rots, skew);
            const ForeStats s3 = measure(images, p3);
            const ForeStats s5 = measure(images, p5);
            std::printf("squares %.0f x 24 px, skew %.0f deg (width %.1f px):\n", sh, skew,
                        width_of(sh, skew));
            print_stats("ring 3", s3);
            print_stats("ring 5", s5);
            EXPECT_EQ(s3.false_pos, 0);
            if (sh >= 8) {
                EXPECT_GE(s3.rate(), 0.97) << sh << " skew " << skew;
                EXPECT_GE(s3.r_rate(), 0.98) << sh << " skew " << skew;
                EXPECT_LE(s3.rmse(), 0.05) << sh << " skew " << skew;
                EXPECT_LE(s3.r_rmse(), 0.05) << sh << " skew " << skew;
            } else {  // the reason for the small ring
                EXPECT_GE(s3.rate(), 0.90) << sh << " skew " << skew;
                EXPECT_LE(s3.rmse(), 0.08) << sh << " skew " << skew;
                EXPECT_LT(s5.rate(), 0.5) << sh << " skew " << skew;
            }
        }
    }
}

// Where to switch (kXCornerSmallRingBelowPx): radius 5's detection rate against the squares'
// width, clean (blur 0.7, contrast 190) and poor (blur 1.4, contrast 80, skew 30), and both radii's
// RMSE. Measured (x86-64): radius 5 holds >= 95% from a width of 8 px (clean) or 9.1 px (poor,
// exactly 95.0% there), and falls to 0-27% at 7 px; radius 3's RMSE is 0.002-0.01 px worse than
// radius 5's at every width where radius 5 works (its symmetry window is 3 px instead of 4), and
// under poor conditions it also detects less (95.5% at 11 px against 100%). So radius 3 only
// below radius 5's cliff, with a margin: 10 px.
TEST(XCornerForeshortened, RingRadiusThreshold) {
    const std::vector<double> rots = {0, 45, 105};
    struct Cond {
        double blur, contrast, skew;
    };
    const XCornerParams p3 = xcorner_params_for_ring_radius(3);
    const XCornerParams p5;
    for (const Cond c : {Cond{0.7, 190, 0}, Cond{0.7, 190, 30}, Cond{1.4, 80, 30}}) {
        std::printf("blur %.1f contrast %.0f skew %.0f:\n", c.blur, c.contrast, c.skew);
        for (double sh : {7.0, 8.0, 9.0, 10.0, 12.0, 14.0}) {
            const double width = width_of(sh, c.skew);
            const auto images = foreshortened_images(sh, 24, rots, c.skew, c.blur, c.contrast);
            const ForeStats s3 = measure(images, p3);
            const ForeStats s5 = measure(images, p5);
            std::printf(
                "  width %5.2f px: ring 5 %6.2f%% RMSE %.4f | ring 3 %6.2f%% RMSE %.4f | pick %d\n",
                width, 100 * s5.rate(), s5.rmse(), 100 * s3.rate(), s3.rmse(),
                xcorner_ring_radius_for_square_px(static_cast<float>(width)));
            if (width >= kXCornerSmallRingBelowPx) {
                EXPECT_GE(s5.rate(), 0.95) << "width " << width;
                EXPECT_EQ(xcorner_ring_radius_for_square_px(static_cast<float>(width)), 5);
            } else {
                EXPECT_EQ(xcorner_ring_radius_for_square_px(static_cast<float>(width)), 3);
            }
            if (width < 7.5) {
                EXPECT_LT(s5.rate(), 0.95) << "width " << width;
            }
            if (s5.rate() >= 0.95) {  // where both work, radius 5 is the more precise
                EXPECT_LE(s5.rmse(), s3.rmse() + 0.002) << "width " << width;
            }
        }
    }
}
}  // namespace
}  // namespace skincap::core
