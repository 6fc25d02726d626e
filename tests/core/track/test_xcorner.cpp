// SPDX-License-Identifier: Apache-2.0
// X-corner detector, quick tests (also run under qemu-aarch64): the response is the ChESS formula,
// input checks, local refinement from perturbed predictions, no detection on clutter, the sparse
// response against the dense one, and a golden digest that must be the same bytes on x86-64 and
// aarch64. The heavier accuracy suites (synthetic
// boards, OpenCV's sample photos) are in test_xcorner_heavy.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <type_traits>
#include <vector>

#include "skincap/core/track/xcorner.hpp"
#include "xcorner_test_support.hpp"

namespace skincap::core {
namespace {

using namespace xtest;  // NOLINT(google-build-using-namespace)

TEST(XCorner, NoFalsePositivesOnClutter) {
    for (int radius : {5, 10}) {
        for (uint64_t seed : {11u, 12u}) {
            const cv::Mat img = clutter_image(seed);
            XCornerParams p;
            p.ring_radius_px = radius;
            std::vector<XCorner> det;
            ASSERT_TRUE(detect_xcorners(img, p, det).ok());
            std::printf("clutter seed %d radius %d: %zu detections\n", static_cast<int>(seed),
                        radius, det.size());
            for (const XCorner& c : det)
                std::printf("  at (%.2f, %.2f) response %d contrast %d\n", c.position_px.x,
                            c.position_px.y, c.response, c.contrast);
            EXPECT_TRUE(det.empty());
        }
    }
}

// ChESS's R at (x, y) with the ring's 16 offsets d, in doubles (the reference for the integers).
double chess_r(const cv::Mat& img, int x, int y, const int (&d)[16][2]) {
    double I[16], ring = 0;
    for (int n = 0; n < 16; ++n) {
        I[n] = img.at<uint8_t>(y + d[n][1], x + d[n][0]);
        ring += I[n];
    }
    double sr = 0, dr = 0;
    for (int n = 0; n < 4; ++n)
        sr += std::fabs(I[n] + I[n + 8] - I[n + 4] - I[n + 12]);
    for (int n = 0; n < 8; ++n)
        dr += std::fabs(I[n] - I[n + 8]);
    const double local =
        (img.at<uint8_t>(y, x) + img.at<uint8_t>(y, x - 1) + img.at<uint8_t>(y, x + 1) +
         img.at<uint8_t>(y - 1, x) + img.at<uint8_t>(y + 1, x)) /
        5.0;
    return sr - dr - 16 * std::fabs(ring / 16 - local);
}

// ---------------------------------------------------------------------------------------------
// The response map is the paper's formula, pixel for pixel.
TEST(XCorner, ResponseIsChessFormula) {
    cv::Mat img(60, 70, CV_8UC1);
    uint64_t s = 5;
    for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x)
            img.at<uint8_t>(y, x) = static_cast<uint8_t>(splitmix64(s) & 255);
    for (int radius : {5, 10}) {
        cv::Mat r;
        ASSERT_TRUE(xcorner_response_map(img, radius, r).ok());
        const int d5[16][2] = {{5, 0},  {5, 2},  {3, 3},  {2, 5},   {0, 5},   {-2, 5},
                               {-3, 3}, {-5, 2}, {-5, 0}, {-5, -2}, {-3, -3}, {-2, -5},
                               {0, -5}, {2, -5}, {3, -3}, {5, -2}};
        const int d10[16][2] = {{10, 0},  {9, 4},  {7, 7},   {4, 9},   {0, 10},  {-4, 9},
                                {-7, 7},  {-9, 4}, {-10, 0}, {-9, -4}, {-7, -7}, {-4, -9},
                                {0, -10}, {4, -9}, {7, -7},  {9, -4}};
        const auto& d = radius == 5 ? d5 : d10;
        for (int y = radius + 1; y < img.rows - radius - 1; ++y)
            for (int x = radius + 1; x < img.cols - radius - 1; ++x)
                ASSERT_NEAR(r.at<int16_t>(y, x), 5 * chess_r(img, x, y, d), 1e-6)
                    << x << "," << y << " r" << radius;
    }
}

TEST(XCorner, RejectsBadInput) {
    std::vector<XCorner> det;
    EXPECT_FALSE(detect_xcorners(cv::Mat(), XCornerParams{}, det).ok());
    EXPECT_FALSE(detect_xcorners(cv::Mat(100, 100, CV_8UC3), XCornerParams{}, det).ok());
    XCornerParams p;
    p.ring_radius_px = 7;
    EXPECT_FALSE(detect_xcorners(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), p, det).ok());
    EXPECT_FALSE(validate_xcorner_params(p).ok());
    p = XCornerParams{};
    p.refine_radius_px = 9;
    EXPECT_FALSE(validate_xcorner_params(p).ok());
    std::vector<XCornerFix> fx;
    EXPECT_FALSE(refine_xcorners(cv::Mat(100, 100, CV_16UC1), {}, 3, fx).ok());
    EXPECT_FALSE(refine_xcorners(cv::Mat(100, 100, CV_8UC1), {}, -1, fx).ok());
    // Tiny images are fine, just cornerless.
    EXPECT_TRUE(detect_xcorners(cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)), XCornerParams{}, det).ok());
    EXPECT_TRUE(det.empty());
}

// ---------------------------------------------------------------------------------------------
// Local refinement: predictions up to 3 px off converge onto the corner (and onto exactly what
// full detection reports); flat areas and edges report not found.
TEST(XCorner, RefineConvergesFromPerturbedPredictions) {
    const cv::Size size(640, 480);
    Board b;
    b.nx = 26;
    b.ny = 20;
    b.H = board_homography(size, b.nx, b.ny, 30, 23, 30);
    const cv::Mat img = finish(render_board(size, b, 8), 0.8, 2, 7);
    std::vector<XCorner> det;
    ASSERT_TRUE(detect_xcorners(img, XCornerParams{}, det).ok());
    const Truth t = interior_corners(b, size, 20);
    std::vector<cv::Point2f> pred;
    std::vector<int> which;
    uint64_t s = 3;
    const int offs[][2] = {{3, 3}, {-3, 3}, {3, -3}, {-3, -3}, {3, 0}, {0, -3}, {0, 0}};
    for (size_t k = 0; k < t.corners.size(); ++k) {
        for (const auto& o : offs) {
            pred.emplace_back(static_cast<float>(t.corners[k].x + o[0]),
                              static_cast<float>(t.corners[k].y + o[1]));
            which.push_back(static_cast<int>(k));
        }
        const float rx = static_cast<float>(uniform01(s) * 6 - 3);
        const float ry = static_cast<float>(uniform01(s) * 6 - 3);
        pred.emplace_back(static_cast<float>(t.corners[k].x) + rx,
                          static_cast<float>(t.corners[k].y) + ry);
        which.push_back(static_cast<int>(k));
    }
    std::vector<XCornerFix> fx;
    ASSERT_TRUE(refine_xcorners(img, pred, 4, fx).ok());
    ASSERT_EQ(fx.size(), pred.size());
    int found = 0, same = 0;
    double sum = 0, mx = 0;
    for (size_t i = 0; i < fx.size(); ++i) {
        if (!fx[i].found)
            continue;
        ++found;
        const cv::Point2d q = t.corners[which[i]];
        const double e =
            std::hypot(fx[i].corner.position_px.x - q.x, fx[i].corner.position_px.y - q.y);
        sum += e;
        mx = std::max(mx, e);
        const int d = nearest(det, q, 1.5, nullptr);
        if (d >= 0 && det[d].x_q8 == fx[i].corner.x_q8 && det[d].y_q8 == fx[i].corner.y_q8)
            ++same;
    }
    std::printf(
        "refine: %d of %zu predictions found, error mean %.4f max %.4f px, %d identical "
        "to detection\n",
        found, pred.size(), sum / std::max(1, found), mx, same);
    EXPECT_EQ(found, static_cast<int>(pred.size()));
    EXPECT_LT(sum / found, 0.1);
    EXPECT_LT(mx, 0.3);
    EXPECT_EQ(same, found);

    // Not found: centres of squares (flat), midpoints of edges, the plain margin, the border, NaN.
    std::vector<cv::Point2f> bad;
    for (int j = 3; j < 15; j += 3)
        for (int i = 3; i < 20; i += 4) {
            bad.emplace_back(cv::Point2f(apply(b.H, i + 0.5, j + 0.5)));  // flat, light or dark
            bad.emplace_back(cv::Point2f(apply(b.H, i + 0.5, j)));        // on an edge
            bad.emplace_back(cv::Point2f(apply(b.H, i, j + 0.5)));        // on the other edge
        }
    bad.emplace_back(3.f, 3.f);
    bad.emplace_back(std::nanf(""), 10.f);
    ASSERT_TRUE(refine_xcorners(img, bad, 4, fx).ok());
    for (size_t i = 0; i < bad.size(); ++i)
        EXPECT_FALSE(fx[i].found) << "prediction " << bad[i] << " " << fx[i].corner.position_px;
    EXPECT_EQ(fx[bad.size() - 1].reason, XCornerReject::outside_image);
    for (uint8_t v : {0, 255, 128}) {
        const cv::Mat plain(240, 320, CV_8UC1, cv::Scalar(v));
        ASSERT_TRUE(refine_xcorners(plain, {{100.f, 100.f}, {160.3f, 120.7f}}, 4, fx).ok());
        EXPECT_FALSE(fx[0].found);
        EXPECT_FALSE(fx[1].found);
        EXPECT_EQ(fx[0].reason, XCornerReject::low_response);
    }
}

// ---------------------------------------------------------------------------------------------
// Corners 6-12 px from the image border (inside the refinement's margin: the arm leaving the
// frame) are still found, as precisely as inside (the neighbourhood mirrored beyond the border);
// closer than the ring radius, never. Both ring radii, each border.
TEST(XCorner, RefineFindsCornersAtTheImageBorder) {
    const cv::Size size(320, 240);
    Board b;
    b.nx = 16;
    b.ny = 12;
    b.H = board_homography(size, b.nx, b.ny, 26.3, 7, 12);  // overfills the image
    const cv::Mat img = finish(render_board(size, b, 8), 0.8, 2, 11);
    for (int ring : {5, 3}) {
        const XCornerParams p = xcorner_params_for_ring_radius(ring);
        std::vector<cv::Point2f> near, far, inside;
        std::vector<cv::Point2d> near_truth, inside_truth;
        for (int j = 1; j < b.ny; ++j) {
            for (int i = 1; i < b.nx; ++i) {
                const cv::Point2d q = apply(b.H, i, j);
                const double d = std::min({q.x, q.y, size.width - 1 - q.x, size.height - 1 - q.y});
                const cv::Point2f pred(static_cast<float>(q.x + 0.8),
                                       static_cast<float>(q.y - 0.6));
                if (d >= 6 && d < 12)
                    near.push_back(pred), near_truth.push_back(q);
                else if (d >= -10 && d < ring - 0.5)
                    far.push_back(pred);
                else if (d >= 20)
                    inside.push_back(pred), inside_truth.push_back(q);
            }
        }
        ASSERT_GE(near.size(), 8u);
        ASSERT_GE(far.size(), 8u);
        std::vector<XCornerFix> fx;
        double worst_inside = 0;
        ASSERT_TRUE(refine_xcorners(img, inside, 3, fx, p).ok());
        for (size_t k = 0; k < inside.size(); ++k) {
            ASSERT_TRUE(fx[k].found) << "ring " << ring << " " << inside_truth[k];
            const cv::Point2f c = fx[k].corner.position_px;
            worst_inside = std::max(worst_inside,
                                    std::hypot(c.x - inside_truth[k].x, c.y - inside_truth[k].y));
        }
        ASSERT_TRUE(refine_xcorners(img, near, 3, fx, p).ok());
        double sum = 0, mx = 0;
        for (size_t k = 0; k < near.size(); ++k) {
            ASSERT_TRUE(fx[k].found) << "ring " << ring << " corner " << near_truth[k] << " "
                                     << xcorner_reject_name(fx[k].reason);
            const XCorner& c = fx[k].corner;
            EXPECT_EQ(c.position_px.x * 256.0f, static_cast<float>(c.x_q8));  // image coordinates
            const double e =
                std::hypot(c.position_px.x - near_truth[k].x, c.position_px.y - near_truth[k].y);
            sum += e;
            mx = std::max(mx, e);
        }
        std::printf(
            "ring %d: %zu corners 6-12 px from the border, error mean %.4f max %.4f px "
            "(inside: max %.4f px)\n",
            ring, near.size(), sum / near.size(), mx, worst_inside);
        EXPECT_LT(sum / near.size(), 0.1);
        EXPECT_LT(mx, std::max(0.3, 1.5 * worst_inside));
        ASSERT_TRUE(refine_xcorners(img, far, 3, fx, p).ok());
        for (size_t k = 0; k < far.size(); ++k)
            EXPECT_FALSE(fx[k].found) << "ring " << ring << " prediction " << far[k];
    }
}

// ---------------------------------------------------------------------------------------------
// The sparse response (every other row in full, the rows between only near strong blocks) finds
// exactly what the dense one does.
TEST(XCorner, SparseResponseMatchesDense) {
    const cv::Size size(480, 360);
    Board b;
    b.nx = 22;
    b.ny = 18;
    b.H = board_homography(size, b.nx, b.ny, 26, 31, 40);
    const cv::Mat board = finish(render_board(size, b, 8), 0.9, 2, 21);
    const cv::Mat clutter = clutter_image(31);
    for (const cv::Mat* img : {&board, &clutter}) {
        for (int radius : {5, 10}) {
            XCornerParams p;
            p.ring_radius_px = radius;
            std::vector<XCorner> sparse, dense;
            ASSERT_TRUE(detect_xcorners(*img, p, sparse).ok());
            p.dense_response = true;
            ASSERT_TRUE(detect_xcorners(*img, p, dense).ok());
            ASSERT_EQ(sparse.size(), dense.size()) << "radius " << radius;
            for (size_t i = 0; i < sparse.size(); ++i) {
                EXPECT_EQ(sparse[i].x_q8, dense[i].x_q8);
                EXPECT_EQ(sparse[i].y_q8, dense[i].y_q8);
                EXPECT_EQ(sparse[i].response, dense[i].response);
            }
            if (img == &board) {
                EXPECT_GT(sparse.size(), 150u);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Golden output. The input is made with integers only (an affine board supersampled 4x4 with
// fixed-point coordinates, a binomial blur, splitmix64 noise, a patch of clutter), so it is the
// same bytes on every machine; detection and refinement must then give the same bytes too. The
// same test binary runs natively and, cross-compiled, under qemu-aarch64: both must match the
// digests below.
uint64_t fnv1a(uint64_t h, const void* data, size_t n) {
    const auto* p = static_cast<const uint8_t*>(data);
    for (size_t i = 0; i < n; ++i) {
        h ^= p[i];
        h *= 0x100000001b3ull;
    }
    return h;
}
template <class T>
uint64_t fnv1a(uint64_t h, T v) {
    static_assert(std::is_integral_v<T>);
    uint8_t b[sizeof(T)];
    for (size_t i = 0; i < sizeof(T); ++i)  // little-endian bytes, whatever the machine
        b[i] = static_cast<uint8_t>(static_cast<uint64_t>(v) >> (8 * i));
    return fnv1a(h, b, sizeof b);
}
constexpr uint64_t kFnvBasis = 0xcbf29ce484222325ull;

// A board of nu x nv squares drawn in integers (4x4 supersamples; board coordinates u, v in
// 1/2^20 squares of the supersample position in 1/8 px), white outside the board.
cv::Mat integer_board(int W, int H, int64_t au, int64_t bu, int64_t cu, int64_t av, int64_t bv,
                      int64_t cv0, int64_t nu, int64_t nv) {
    cv::Mat img(H, W, CV_8UC1);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            int light = 0;
            for (int j = 0; j < 4; ++j)
                for (int i = 0; i < 4; ++i) {
                    const int64_t sx = 8 * x + 2 * i - 3, sy = 8 * y + 2 * j - 3;
                    const int64_t u = au * sx + bu * sy + cu, v = av * sx + bv * sy + cv0;
                    const int64_t iu = u >> 20, iv = v >> 20;
                    const bool on_board = iu >= 0 && iu < nu && iv >= 0 && iv < nv;
                    light += (!on_board || ((iu + iv) & 1) == 0) ? 1 : 0;
                }
            img.at<uint8_t>(y, x) = static_cast<uint8_t>(35 + (180 * light + 8) / 16);
        }
    return img;
}

cv::Mat golden_input() {
    const int W = 320, H = 240;
    // Board coordinates u, v in 1/2^20 squares of the supersample position (8 x, 8 y) in 1/8 px:
    // about 19 px squares, rotated ~21 deg, sheared (a foreshortened look).
    const int64_t au = 6200, bu = 2400, cu = -3953000;  // board centre (6, 5) at pixel (160, 120)
    const int64_t av = -2900, bv = 6500, cv0 = 2716000;
    cv::Mat img = integer_board(W, H, au, bu, cu, av, bv, cv0, 12, 10);
    // Clutter: a dark bar, a T-junction and a grey block in the top-left corner.
    for (int y = 4; y < 60; ++y)
        for (int x = 4; x < 90; ++x) {
            uint8_t v = 215;
            if (y >= 30 && x < 45)
                v = 40;
            else if (y >= 30)
                v = 120;
            if (x >= 60 && x < 66 && y < 28)
                v = 30;
            img.at<uint8_t>(y, x) = v;
        }
    // Binomial 3x3 blur (rounded) and uniform noise in [-4, 4].
    cv::Mat out = img.clone();
    uint64_t s = 2024;
    for (int y = 1; y < H - 1; ++y)
        for (int x = 1; x < W - 1; ++x) {
            int acc = 0;
            for (int j = -1; j <= 1; ++j)
                for (int i = -1; i <= 1; ++i)
                    acc += (2 - std::abs(i)) * (2 - std::abs(j)) * img.at<uint8_t>(y + j, x + i);
            const int v = (acc + 8) / 16 + static_cast<int>(splitmix64(s) % 9) - 4;
            out.at<uint8_t>(y, x) = static_cast<uint8_t>(std::clamp(v, 0, 255));
        }
    return out;
}

uint64_t digest(uint64_t h, const XCorner& c) {
    h = fnv1a(h, c.x_q8);
    h = fnv1a(h, c.y_q8);
    h = fnv1a(h, c.response);
    h = fnv1a(h, c.contrast);
    h = fnv1a(h, c.axis_angle[0]);
    h = fnv1a(h, c.axis_angle[1]);
    h = fnv1a(h, c.bright_angle);
    return fnv1a(h, c.polarity);
}

// The fixes' digest (found, reason, the corner), and how many were found.
uint64_t digest_fixes(const std::vector<XCornerFix>& fix, int& found) {
    uint64_t h = fnv1a(kFnvBasis, static_cast<uint32_t>(fix.size()));
    found = 0;
    for (const XCornerFix& f : fix) {
        found += f.found ? 1 : 0;
        h = fnv1a(h, static_cast<uint8_t>(f.found));
        h = fnv1a(h, static_cast<uint8_t>(f.reason));
        h = digest(h, f.corner);
    }
    return h;
}

TEST(XCorner, GoldenDigestBitIdentical) {
    const cv::Mat img = golden_input();
    uint64_t h_in = kFnvBasis;
    for (int y = 0; y < img.rows; ++y)
        h_in = fnv1a(h_in, img.ptr<uint8_t>(y), static_cast<size_t>(img.cols));

    std::vector<XCorner> det;
    ASSERT_TRUE(detect_xcorners(img, XCornerParams{}, det).ok());
    uint64_t h_det = fnv1a(kFnvBasis, static_cast<uint32_t>(det.size()));
    for (const XCorner& c : det)
        h_det = digest(h_det, c);

    // Refinement from the detections moved by up to +-3 px (exact eighths), plus flat places.
    std::vector<cv::Point2f> pred;
    uint64_t s = 77;
    for (const XCorner& c : det) {
        const float dx = static_cast<float>(static_cast<int>(splitmix64(s) % 49) - 24) / 8.f;
        const float dy = static_cast<float>(static_cast<int>(splitmix64(s) % 49) - 24) / 8.f;
        pred.emplace_back(c.position_px.x + dx, c.position_px.y + dy);
    }
    pred.emplace_back(20.f, 20.f);
    pred.emplace_back(300.f, 220.f);
    std::vector<XCornerFix> fix;
    ASSERT_TRUE(refine_xcorners(img, pred, 4, fix).ok());
    int found = 0;
    const uint64_t h_fix = digest_fixes(fix, found);
    std::printf("golden: input %016llx, %zu detections %016llx, %d of %zu refined %016llx\n",
                static_cast<unsigned long long>(h_in), det.size(),
                static_cast<unsigned long long>(h_det), found, fix.size(),
                static_cast<unsigned long long>(h_fix));
    EXPECT_GE(det.size(), 80u);
    EXPECT_GE(found, static_cast<int>(det.size()) - 2);
    EXPECT_EQ(h_in, 0xd70e8f1774be2106ull);
    EXPECT_EQ(h_det, 0x1c31215a2163f7b6ull);
    EXPECT_EQ(h_fix, 0x22bd56f8880d7c9full);
}

// The same kind of integer-only input, foreshortened 9 x 24 px squares rotated 30 deg (the small
// scale's regime, no clutter): radius 5 and 10 digests taken before the radius-3 ring was added
// (outputs on existing inputs must not change), radius 3's own (the same bytes on aarch64).
// Radius 10 finds no corner here; its two flat predictions lie within its 18 px margin, whose
// windows are searched whole since the border patch (the best pixel of a not-found fix moved).
cv::Mat golden_foreshortened_input() {
    const int W = 320, H = 240;
    // u (the 9 px direction), v (24 px) in 1/2^20 squares per 1/8 px: board point (15.3, 5.4)
    // at pixel (160, 120).
    const int64_t au = 12612, bu = 7282, cu = -7090867;
    const int64_t av = -2731, bv = 4730, cv0 = 4617190;
    cv::Mat img = integer_board(W, H, au, bu, cu, av, bv, cv0, 30, 11);
    cv::Mat out = img.clone();
    uint64_t s = 4048;
    for (int y = 1; y < H - 1; ++y)
        for (int x = 1; x < W - 1; ++x) {
            int acc = 0;
            for (int j = -1; j <= 1; ++j)
                for (int i = -1; i <= 1; ++i)
                    acc += (2 - std::abs(i)) * (2 - std::abs(j)) * img.at<uint8_t>(y + j, x + i);
            const int v = (acc + 8) / 16 + static_cast<int>(splitmix64(s) % 9) - 4;
            out.at<uint8_t>(y, x) = static_cast<uint8_t>(std::clamp(v, 0, 255));
        }
    return out;
}

struct GoldenRun {
    size_t detections = 0;
    int refined = 0;
    uint64_t h_det = 0, h_fix = 0;
};

GoldenRun golden_run(const cv::Mat& img, const XCornerParams& p) {
    GoldenRun g;
    std::vector<XCorner> det;
    EXPECT_TRUE(detect_xcorners(img, p, det).ok());
    g.detections = det.size();
    g.h_det = fnv1a(kFnvBasis, static_cast<uint32_t>(det.size()));
    for (const XCorner& c : det)
        g.h_det = digest(g.h_det, c);
    // Refinement from the detections moved by up to +-2 px (exact eighths), plus flat places.
    std::vector<cv::Point2f> pred;
    uint64_t s = 91;
    for (const XCorner& c : det) {
        const float dx = static_cast<float>(static_cast<int>(splitmix64(s) % 33) - 16) / 8.f;
        const float dy = static_cast<float>(static_cast<int>(splitmix64(s) % 33) - 16) / 8.f;
        pred.emplace_back(c.position_px.x + dx, c.position_px.y + dy);
    }
    pred.emplace_back(20.f, 20.f);
    pred.emplace_back(300.f, 220.f);
    std::vector<XCornerFix> fix;
    EXPECT_TRUE(refine_xcorners(img, pred, 3, fix, p).ok());
    g.h_fix = digest_fixes(fix, g.refined);
    return g;
}

TEST(XCorner, GoldenDigestForeshortened) {
    const cv::Mat img = golden_foreshortened_input();
    uint64_t h_in = kFnvBasis;
    for (int y = 0; y < img.rows; ++y)
        h_in = fnv1a(h_in, img.ptr<uint8_t>(y), static_cast<size_t>(img.cols));
    std::printf("golden foreshortened: input %016llx\n", static_cast<unsigned long long>(h_in));
    EXPECT_EQ(h_in, 0x3a91432471646175ull);
    struct Case {
        int ring, refine;
        uint64_t h_det, h_fix;
    };
    const Case cases[] = {{5, 4, 0x6dffdf5dd9a12116ull, 0x3ffd68ff48aaeeb8ull},
                          {5, 2, 0x386dc103cb72363cull, 0xbfb7b2921f6dba44ull},
                          {10, 4, 0x4d25767f9dce13f5ull, 0x6f9ac62d4ac1f5a2ull},
                          {3, 3, 0xbb04b18ddfc39d10ull, 0xfbf604aa4e54a89dull},
                          {3, 2, 0x602efff121df3883ull, 0xf0f779496c9ff0a0ull}};
    for (const Case& c : cases) {
        XCornerParams p;
        p.ring_radius_px = c.ring;
        p.refine_radius_px = c.refine;
        const GoldenRun g = golden_run(img, p);
        std::printf("  ring %d refine %d: %zu detections %016llx, %d of %zu refined %016llx\n",
                    c.ring, c.refine, g.detections, static_cast<unsigned long long>(g.h_det),
                    g.refined, g.detections + 2, static_cast<unsigned long long>(g.h_fix));
        EXPECT_EQ(g.h_det, c.h_det) << "ring " << c.ring << " refine " << c.refine;
        EXPECT_EQ(g.h_fix, c.h_fix) << "ring " << c.ring << " refine " << c.refine;
    }
}

// ---------------------------------------------------------------------------------------------
// The search adapted to the local foreshortening (refine_xcorners_affine).

// The image vectors of one square of b along u and v at board point (i, j).
XCornerAffinePrediction affine_prediction(const Board& b, int i, int j, cv::Point2f off) {
    const cv::Point2d o = apply(b.H, i, j);
    return {cv::Point2f(o) + off, cv::Point2f(apply(b.H, i + 1, j) - o),
            cv::Point2f(apply(b.H, i, j + 1) - o)};
}

// Mapped back, a fix has the image's edge lines (the board's u and v directions, within 3 deg),
// and the plain search's polarity and bright bisector (within 22 deg: radius 3's sectors are
// coarse) where both find the corner: 9 x 24 px squares at three turns in the image. Position
// within 0.1 px RMSE. (On such boards, evenly lit and flat, the small ring finds the squeezed
// corners too: where the affine search finds what the rings miss is on a curved, shaded sleeve,
// Tracker.AffineSearchFindsGrazingCornersAtTheirTrueProjections.)
TEST(XCornerAffine, AnglesPolarityAndPositionAreTheImages) {
    const cv::Size size(320, 240);
    auto angle_of = [](cv::Point2f d) {  // line direction, [0, 32768)
        double a = std::atan2(double(d.y), double(d.x)) * 65536.0 / (2 * CV_PI);
        while (a < 0)
            a += 32768;
        while (a >= 32768)
            a -= 32768;
        return int(a);
    };
    auto diff = [](int a, int c) {
        const int d = std::abs(a - c) % 32768;
        return std::min(d, 32768 - d);
    };
    for (const double rot : {20.0, 75.0, 130.0}) {
        const Board b = foreshortened_board(size, 9, 24, rot, 0.3, -0.2);
        const cv::Mat img = finish(render_board(size, b, 8), 0.7, 1, 3);
        const Truth t = interior_corners(b, size, 30);
        std::vector<XCornerAffinePrediction> pa;
        std::vector<cv::Point2f> pp;
        for (size_t k = 0; k < t.corners.size(); ++k) {
            pa.push_back(affine_prediction(b, t.ij[k].x, t.ij[k].y, {0.4f, -0.3f}));
            pp.push_back(pa.back().position_px);
        }
        std::vector<XCornerFix> fa, fp;
        ASSERT_TRUE(refine_xcorners_affine(img, pa, 28, 6, fa).ok());
        ASSERT_TRUE(refine_xcorners(img, pp, 2, fp, xcorner_params_for_ring_radius(3)).ok());
        int both = 0, na = 0;
        double sum2 = 0;
        for (size_t k = 0; k < fa.size(); ++k) {
            if (!fa[k].found)
                continue;
            ++na;
            const XCorner& a = fa[k].corner;
            const double e = cv::norm(cv::Point2d(a.position_px) - t.corners[k]);
            sum2 += e * e;
            EXPECT_EQ(a.x_q8, std::lround(double(a.position_px.x) * kXCornerPosScale));
            int lu = angle_of(pa[k].square_u_px), lv = angle_of(pa[k].square_v_px);
            if (lu > lv)
                std::swap(lu, lv);
            EXPECT_LT(diff(a.axis_angle[0], lu), 546) << "rot " << rot << " " << t.ij[k];
            EXPECT_LT(diff(a.axis_angle[1], lv), 546) << "rot " << rot << " " << t.ij[k];
            if (!fp[k].found)
                continue;
            ++both;
            const XCorner& c = fp[k].corner;
            EXPECT_EQ(a.polarity, c.polarity) << "rot " << rot << " corner " << t.ij[k];
            EXPECT_LT(diff(a.bright_angle, c.bright_angle), 4096) << "rot " << rot;
        }
        std::printf("rot %.0f: %zu corners, affine %d (rmse %.4f px), both %d\n", rot, fa.size(),
                    na, std::sqrt(sum2 / std::max(1, na)), both);
        EXPECT_GE(na, int(0.95 * double(fa.size()))) << "rot " << rot;
        EXPECT_GE(both, int(0.8 * double(fa.size()))) << "rot " << rot;
        EXPECT_LT(std::sqrt(sum2 / std::max(1, na)), 0.1) << "rot " << rot;
    }
}

TEST(XCornerAffine, RejectsBadInput) {
    const cv::Size size(320, 240);
    const Board b = foreshortened_board(size, 9, 24, 20, 0.3, -0.2);
    const cv::Mat img = finish(render_board(size, b, 8), 0.7, 1, 3);
    const XCornerAffinePrediction ok = affine_prediction(b, b.nx / 2, b.ny / 2, {0.f, 0.f});
    std::vector<XCornerFix> f;
    EXPECT_FALSE(refine_xcorners_affine(img, {ok}, 7, 3, f).ok());  // canonical square 8..64
    EXPECT_FALSE(refine_xcorners_affine(img, {ok}, 65, 3, f).ok());
    EXPECT_FALSE(refine_xcorners_affine(img, {ok}, 28, 15, f).ok());  // search within half of it
    EXPECT_FALSE(refine_xcorners_affine(img, {ok}, 28, -1, f).ok());
    EXPECT_FALSE(refine_xcorners_affine(cv::Mat(), {ok}, 28, 6, f).ok());
    EXPECT_FALSE(refine_xcorners_affine(cv::Mat(10, 10, CV_16UC1), {ok}, 28, 6, f).ok());
    XCornerParams bad;
    bad.ring_radius_px = 4;
    EXPECT_FALSE(refine_xcorners_affine(img, {ok}, 28, 6, f, bad).ok());
    // Not found: NaN, off the image, parallel sides, a side longer than 64 px, a flat image.
    const float nan = std::nanf("");
    const std::vector<XCornerAffinePrediction> bad_pred = {
        {{nan, 10.f}, ok.square_u_px, ok.square_v_px},
        {{-5.f, 10.f}, ok.square_u_px, ok.square_v_px},
        {ok.position_px, ok.square_u_px, 2.f * ok.square_u_px},
        {ok.position_px, ok.square_u_px, {0.f, nan}},
        {ok.position_px, ok.square_u_px, {70.f, 0.f}},
        ok};
    ASSERT_TRUE(refine_xcorners_affine(img, bad_pred, 28, 6, f).ok());
    ASSERT_EQ(f.size(), bad_pred.size());
    for (size_t k = 0; k + 1 < bad_pred.size(); ++k) {
        EXPECT_FALSE(f[k].found) << k;
        EXPECT_EQ(f[k].reason, XCornerReject::outside_image) << k;
    }
    EXPECT_TRUE(f.back().found);
    const cv::Mat flat(240, 320, CV_8UC1, cv::Scalar(128));
    ASSERT_TRUE(refine_xcorners_affine(flat, {ok}, 28, 6, f).ok());
    EXPECT_FALSE(f[0].found);
    EXPECT_EQ(f[0].reason, XCornerReject::low_response);
}

// The same bytes on x86-64 and aarch64 (integer resampling, CORDIC angles, IEEE + - * / only):
// the foreshortened golden input (9 x 24 px squares), predictions at the ring-5 detections moved
// by up to +-2 px, the squares from the board's integer map.
TEST(XCornerAffine, GoldenDigestBitIdentical) {
    const cv::Mat img = golden_foreshortened_input();
    std::vector<XCorner> det;
    ASSERT_TRUE(detect_xcorners(img, XCornerParams{}, det).ok());
    // Board (u, v) per 1/8 px, in 1/2^20 squares (golden_foreshortened_input): its inverse's
    // columns, times 8 / 2^20, are the image vectors of one square.
    const double au = 12612, bu = 7282, av = -2731, bv = 4730, k = 8.0 / 1048576.0;
    const double det_j = (au * bv - bu * av) * k * k;
    const cv::Point2f su(float(bv * k / det_j), float(-av * k / det_j));
    const cv::Point2f sv(float(-bu * k / det_j), float(au * k / det_j));
    std::vector<XCornerAffinePrediction> pred;
    uint64_t s = 17;
    for (const XCorner& c : det) {
        const float dx = static_cast<float>(static_cast<int>(splitmix64(s) % 33) - 16) / 8.f;
        const float dy = static_cast<float>(static_cast<int>(splitmix64(s) % 33) - 16) / 8.f;
        pred.push_back({c.position_px + cv::Point2f(dx, dy), su, sv});
    }
    pred.push_back({{20.f, 20.f}, su, sv});
    std::vector<XCornerFix> fix;
    ASSERT_TRUE(refine_xcorners_affine(img, pred, 28, 6, fix).ok());
    int found = 0;
    const uint64_t h = digest_fixes(fix, found);
    std::printf("golden affine: %d of %zu found %016llx\n", found, fix.size(),
                static_cast<unsigned long long>(h));
    EXPECT_GE(found, int(det.size()) * 9 / 10);
    EXPECT_EQ(h, 0xd015bd728fb13269ull);
}

// ---------------------------------------------------------------------------------------------
// The small ring (radius 3, for squares foreshortened to under 10 px across; accuracy on such
// squares in test_xcorner_heavy.cpp).

TEST(XCornerSmallRing, ResponseIsChessFormula) {
    cv::Mat img(40, 50, CV_8UC1);
    uint64_t s = 9;
    for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x)
            img.at<uint8_t>(y, x) = static_cast<uint8_t>(splitmix64(s) & 255);
    cv::Mat r;
    ASSERT_TRUE(xcorner_response_map(img, 3, r).ok());
    const int d[16][2] = {{3, 0},  {3, 1},  {2, 2},  {1, 3},   {0, 3},   {-1, 3},
                          {-2, 2}, {-3, 1}, {-3, 0}, {-3, -1}, {-2, -2}, {-1, -3},
                          {0, -3}, {1, -3}, {2, -2}, {3, -1}};
    for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x) {
            if (y < 4 || x < 4 || y >= img.rows - 4 || x >= img.cols - 4) {
                ASSERT_EQ(r.at<int16_t>(y, x), 0) << x << "," << y;
                continue;
            }
            ASSERT_NEAR(r.at<int16_t>(y, x), 5 * chess_r(img, x, y, d), 1e-6) << x << "," << y;
        }
}

TEST(XCornerSmallRing, ParamsAndScale) {
    XCornerParams p;
    p.ring_radius_px = 3;  // with the default refine radius 4: rejected
    EXPECT_FALSE(validate_xcorner_params(p).ok());
    const Status st = validate_xcorner_params(p);
    EXPECT_NE(st.error().message.find("2..3"), std::string::npos) << st.error().message;
    for (int refine : {2, 3}) {
        p.refine_radius_px = refine;
        EXPECT_TRUE(validate_xcorner_params(p).ok()) << refine;
    }
    for (int refine : {1, 4, 6, 7}) {
        p.refine_radius_px = refine;
        EXPECT_FALSE(validate_xcorner_params(p).ok()) << refine;
    }
    for (int ring : {5, 10})
        for (int refine = 2; refine <= 6; ++refine) {
            XCornerParams q;
            q.ring_radius_px = ring;
            q.refine_radius_px = refine;
            EXPECT_TRUE(validate_xcorner_params(q).ok()) << ring << " " << refine;
        }
    for (int ring : {0, 2, 4, 6, 7}) {
        XCornerParams q;
        q.ring_radius_px = ring;
        q.refine_radius_px = 3;
        EXPECT_FALSE(validate_xcorner_params(q).ok()) << ring;
        cv::Mat r;
        EXPECT_FALSE(xcorner_response_map(cv::Mat(40, 40, CV_8UC1, cv::Scalar(0)), ring, r).ok());
    }
    std::vector<XCorner> det;
    EXPECT_FALSE(detect_xcorners(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), p, det).ok());

    const XCornerParams s3 = xcorner_params_for_ring_radius(3);
    EXPECT_EQ(s3.ring_radius_px, 3);
    EXPECT_EQ(s3.refine_radius_px, 3);
    EXPECT_EQ(s3.nms_radius_px, 2);
    EXPECT_EQ(s3.min_response, 450);
    EXPECT_TRUE(validate_xcorner_params(s3).ok());
    XCornerParams base;
    base.refine_radius_px = 2;
    base.nms_radius_px = 1;
    const XCornerParams t3 = xcorner_params_for_ring_radius(3, base);
    EXPECT_EQ(t3.refine_radius_px, 2);
    EXPECT_EQ(t3.nms_radius_px, 1);
    const XCornerParams s5 = xcorner_params_for_ring_radius(5);
    EXPECT_EQ(s5.refine_radius_px, XCornerParams{}.refine_radius_px);
    EXPECT_EQ(s5.min_response, XCornerParams{}.min_response);
    EXPECT_EQ(xcorner_params_for_ring_radius(10).ring_radius_px, 10);

    EXPECT_EQ(xcorner_ring_radius_for_square_px(6.f), 3);
    EXPECT_EQ(xcorner_ring_radius_for_square_px(9.9f), 3);
    EXPECT_EQ(xcorner_ring_radius_for_square_px(10.f), 5);
    EXPECT_EQ(xcorner_ring_radius_for_square_px(25.f), 5);
    EXPECT_EQ(xcorner_ring_radius_for_square_px(std::nanf("")), 5);
}

// Radius 3 fires on none of the clutter's edges, T-, Y- and L-junctions, discs, thin-line cross,
// stripes or smooth blobs. The one place it does fire is the text block (top left, 320 x 160 px):
// letters' stroke gaps (between the dot and the stem of a 'j', inside a 'k') are X-like at a
// 3-5 px scale, as large as the squares the ring is for. Measured: 4-6 per image (seeds 11, 12,
// 13, 31); radius 5 and 10 see none. The tracker refines only near predicted lattice corners.
TEST(XCornerSmallRing, NoFalsePositivesOnClutterOutsideText) {
    const cv::Rect text(0, 0, 320, 160);
    for (uint64_t seed : {11u, 12u, 13u, 31u}) {
        const cv::Mat img = clutter_image(seed);
        const XCornerParams p = xcorner_params_for_ring_radius(3);
        std::vector<XCorner> det;
        ASSERT_TRUE(detect_xcorners(img, p, det).ok());
        int in_text = 0;
        for (const XCorner& c : det) {
            const bool t = text.contains(
                cv::Point(static_cast<int>(c.position_px.x), static_cast<int>(c.position_px.y)));
            in_text += t ? 1 : 0;
            EXPECT_TRUE(t) << "seed " << seed << ": at " << c.position_px << " response "
                           << c.response;
        }
        std::printf("clutter seed %d radius 3: %zu detections, %d of them in the text\n",
                    static_cast<int>(seed), det.size(), in_text);
        EXPECT_LE(in_text, 8);
    }
}

// The sparse response finds what the dense one does: everything on a board; on clutter, the same
// outside the text block, and inside it a subset (an isolated one-row spike between letters, 499
// with 19 and -1075 above and below, is seen only densely: not a corner, and rejected by neither).
TEST(XCornerSmallRing, SparseResponseMatchesDense) {
    const cv::Mat fore = golden_foreshortened_input();
    const cv::Mat clutter = clutter_image(31);
    const cv::Mat clutter2 = clutter_image(11);
    const cv::Rect text(0, 0, 320, 160);
    for (const cv::Mat* img : {&fore, &clutter, &clutter2}) {
        XCornerParams p = xcorner_params_for_ring_radius(3);
        std::vector<XCorner> sparse_all, dense_all;
        ASSERT_TRUE(detect_xcorners(*img, p, sparse_all).ok());
        p.dense_response = true;
        ASSERT_TRUE(detect_xcorners(*img, p, dense_all).ok());
        std::vector<XCorner> sparse, dense;
        auto in_text = [&](const XCorner& c) {
            return img != &fore && text.contains(cv::Point(static_cast<int>(c.position_px.x),
                                                           static_cast<int>(c.position_px.y)));
        };
        for (const XCorner& c : sparse_all) {
            if (!in_text(c)) {
                sparse.push_back(c);
                continue;
            }
            bool in_dense = false;
            for (const XCorner& d : dense_all)
                in_dense |= d.x_q8 == c.x_q8 && d.y_q8 == c.y_q8 && d.response == c.response;
            EXPECT_TRUE(in_dense) << c.position_px;
        }
        for (const XCorner& c : dense_all)
            if (!in_text(c))
                dense.push_back(c);
        ASSERT_EQ(sparse.size(), dense.size());
        for (size_t i = 0; i < sparse.size(); ++i) {
            EXPECT_EQ(sparse[i].x_q8, dense[i].x_q8);
            EXPECT_EQ(sparse[i].y_q8, dense[i].y_q8);
            EXPECT_EQ(sparse[i].response, dense[i].response);
        }
        if (img == &fore) {
            EXPECT_EQ(sparse_all.size(), dense_all.size());
            EXPECT_GT(sparse.size(), 200u);
        }
    }
}
}  // namespace
}  // namespace skincap::core
