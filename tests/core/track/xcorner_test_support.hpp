// SPDX-License-Identifier: Apache-2.0
// Test support for the X-corner detector: seeded synthetic boards with known corners
// (supersampled, warped by a homography, blurred, noisy), clutter without any corner, scoring.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "skincap/core/track/xcorner.hpp"

namespace skincap::core::xtest {

inline uint64_t splitmix64(uint64_t& s) {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

inline double uniform01(uint64_t& s) {
    return static_cast<double>(splitmix64(s) >> 11) * 0x1.0p-53;
}

inline double gauss(uint64_t& s) {  // Box-Muller; for noise only (never in the golden input)
    const double u1 = 1.0 - uniform01(s);
    const double u2 = uniform01(s);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// ---------------------------------------------------------------------------------------------
// A board of nx x ny squares (board units: 1 square) seen through the homography H (board ->
// image px, pixel centres at integers), light margin around, anti-aliased by ss x ss supersampling
// of the pixels an edge crosses.
struct Board {
    int nx = 0, ny = 0;
    cv::Matx33d H;
    double dark = 30, light = 220;
};

inline cv::Point2d apply(const cv::Matx33d& H, double x, double y) {
    const cv::Vec3d p = H * cv::Vec3d(x, y, 1.0);
    return {p[0] / p[2], p[1] / p[2]};
}

// Cell id of board point (u, v): square index, or -1 outside the board.
inline int cell_of(const Board& b, cv::Point2d uv) {
    if (uv.x < 0 || uv.y < 0 || uv.x >= b.nx || uv.y >= b.ny)
        return -1;
    return static_cast<int>(std::floor(uv.y)) * b.nx + static_cast<int>(std::floor(uv.x));
}

inline double shade_of(const Board& b, int cell) {
    if (cell < 0)
        return b.light;
    return ((cell / b.nx + cell % b.nx) & 1) ? b.dark : b.light;
}

inline cv::Mat render_board(cv::Size size, const Board& b, int ss = 16) {
    const cv::Matx33d Hi = b.H.inv();
    cv::Mat img(size, CV_64F);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const int c0 = cell_of(b, apply(Hi, x - 0.5, y - 0.5));
            const int c1 = cell_of(b, apply(Hi, x + 0.5, y - 0.5));
            const int c2 = cell_of(b, apply(Hi, x - 0.5, y + 0.5));
            const int c3 = cell_of(b, apply(Hi, x + 0.5, y + 0.5));
            double v;
            if (c0 == c1 && c0 == c2 && c0 == c3) {
                v = shade_of(b, c0);
            } else {
                double acc = 0;
                for (int j = 0; j < ss; ++j)
                    for (int i = 0; i < ss; ++i)
                        acc += shade_of(b, cell_of(b, apply(Hi, x - 0.5 + (i + 0.5) / ss,
                                                            y - 0.5 + (j + 0.5) / ss)));
                v = acc / (ss * ss);
            }
            img.at<double>(y, x) = v;
        }
    }
    return img;
}

inline cv::Mat finish(const cv::Mat& img64, double blur_sigma, double noise_sigma, uint64_t seed) {
    cv::Mat f = img64.clone();
    if (blur_sigma > 0)
        cv::GaussianBlur(img64, f, cv::Size(0, 0), blur_sigma, blur_sigma, cv::BORDER_REPLICATE);
    cv::Mat out(f.size(), CV_8UC1);
    uint64_t s = seed;
    for (int y = 0; y < f.rows; ++y)
        for (int x = 0; x < f.cols; ++x) {
            const double v = f.at<double>(y, x) + (noise_sigma > 0 ? noise_sigma * gauss(s) : 0.0);
            out.at<uint8_t>(y, x) = static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L));
        }
    return out;
}

// Homography of a board of square_px squares, rotated by roll_deg in its plane, tilted by
// tilt_deg about the image's vertical axis, centred in the image, seen by a pinhole camera.
inline cv::Matx33d board_homography(cv::Size size, int nx, int ny, double square_px,
                                    double roll_deg, double tilt_deg) {
    const double f = 1200.0;
    const double r = roll_deg * CV_PI / 180.0;
    const double t = tilt_deg * CV_PI / 180.0;
    const cv::Matx33d Rz(std::cos(r), -std::sin(r), 0, std::sin(r), std::cos(r), 0, 0, 0, 1);
    const cv::Matx33d Ry(std::cos(t), 0, std::sin(t), 0, 1, 0, -std::sin(t), 0, std::cos(t));
    const cv::Matx33d R = Ry * Rz;
    // Board point (u, v) -> plane point (square*(u - nx/2), square*(v - ny/2), 0) in mm = px at
    // depth f, so square_px is the size of a square facing the camera.
    const double z = f;
    const cv::Matx33d K(f, 0, size.width / 2.0 - 0.5, 0, f, size.height / 2.0 - 0.5, 0, 0, 1);
    const cv::Matx33d P(R(0, 0), R(0, 1), 0, R(1, 0), R(1, 1), 0, R(2, 0), R(2, 1), z);
    const cv::Matx33d S(square_px, 0, -square_px * nx / 2.0, 0, square_px, -square_px * ny / 2.0, 0,
                        0, 1);
    return K * P * S;
}

struct Truth {
    std::vector<cv::Point2d> corners;  // interior corners clear of the image border
    std::vector<cv::Point2i> ij;       // their board indices
    std::vector<cv::Point2d> all;      // every interior corner (detections elsewhere are false)
};

inline Truth interior_corners(const Board& b, cv::Size size, double border_px) {
    Truth t;
    for (int j = 1; j < b.ny; ++j)
        for (int i = 1; i < b.nx; ++i) {
            const cv::Point2d p = apply(b.H, i, j);
            t.all.push_back(p);
            if (p.x >= border_px && p.y >= border_px && p.x < size.width - 1 - border_px &&
                p.y < size.height - 1 - border_px) {
                t.corners.push_back(p);
                t.ij.emplace_back(i, j);
            }
        }
    return t;
}

struct Score {
    int truth = 0, found = 0, false_pos = 0;
    double mean_err = 0, max_err = 0;
    std::vector<int> match;      // per truth corner: index of the detection or -1
    std::vector<bool> is_false;  // per detection
};

inline int nearest(const std::vector<XCorner>& det, cv::Point2d p, double tol_px, double* dist) {
    int bi = -1;
    double best = tol_px;
    for (size_t i = 0; i < det.size(); ++i) {
        const double d = std::hypot(det[i].position_px.x - p.x, det[i].position_px.y - p.y);
        if (d < best) {
            best = d;
            bi = static_cast<int>(i);
        }
    }
    if (dist)
        *dist = best;
    return bi;
}

inline Score score(const Truth& t, const std::vector<XCorner>& det, double tol_px = 1.5) {
    Score s;
    s.truth = static_cast<int>(t.corners.size());
    s.match.assign(t.corners.size(), -1);
    for (size_t k = 0; k < t.corners.size(); ++k) {
        double d = 0;
        const int bi = nearest(det, t.corners[k], tol_px, &d);
        if (bi >= 0) {
            s.match[k] = bi;
            ++s.found;
            s.mean_err += d;
            s.max_err = std::max(s.max_err, d);
        }
    }
    if (s.found > 0)
        s.mean_err /= s.found;
    s.is_false.assign(det.size(), true);
    for (const cv::Point2d& p : t.all) {
        const int bi = nearest(det, p, tol_px, nullptr);
        if (bi >= 0)
            s.is_false[bi] = false;
    }
    for (bool f : s.is_false)
        s.false_pos += f ? 1 : 0;
    return s;
}

// Clutter: smooth random blobs, text, a single edge, T- and Y-junctions, rectangles (L corners),
// discs, a cross of thin lines, stripes. No corner at all.
inline cv::Mat clutter_image(uint64_t seed) {
    const cv::Size size(640, 480);
    cv::Mat base(size, CV_64F, cv::Scalar(128));
    uint64_t s = seed;
    for (int k = 0; k < 90; ++k) {
        const double cx = uniform01(s) * size.width, cy = uniform01(s) * size.height;
        const double sig = 4 + 30 * uniform01(s), amp = (uniform01(s) - 0.5) * 200;
        const int r = static_cast<int>(6.4 * sig);  // exp(-20): nothing left beyond
        for (int y = std::max(0, static_cast<int>(cy) - r);
             y < std::min(size.height, static_cast<int>(cy) + r + 1); ++y)
            for (int x = std::max(0, static_cast<int>(cx) - r);
                 x < std::min(size.width, static_cast<int>(cx) + r + 1); ++x) {
                const double d2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (2 * sig * sig);
                if (d2 < 20)
                    base.at<double>(y, x) += amp * std::exp(-d2);
            }
    }
    cv::Mat img;
    base.convertTo(img, CV_8U);
    // Row 0: text, text, a single edge, a T-junction.
    cv::rectangle(img, cv::Rect(0, 0, 320, 160), cv::Scalar(225), cv::FILLED);
    const char* lines[] = {"The quick brown", "fox jumps over", "a lazy dog: 0123", "KLMNOP wxyz"};
    for (int i = 0; i < 4; ++i)
        cv::putText(img, lines[i], cv::Point(6, 32 + 38 * i), cv::FONT_HERSHEY_SIMPLEX,
                    0.9 + 0.1 * i, cv::Scalar(25), 2 + (i & 1), cv::LINE_AA);
    {
        std::vector<cv::Point> half = {{330, 0}, {480, 0}, {395, 160}, {330, 160}};
        cv::rectangle(img, cv::Rect(320, 0, 160, 160), cv::Scalar(230), cv::FILLED);
        cv::fillPoly(img, std::vector<std::vector<cv::Point>>{half}, cv::Scalar(20), cv::LINE_AA);
    }
    cv::rectangle(img, cv::Rect(480, 0, 160, 80), cv::Scalar(210), cv::FILLED);
    cv::rectangle(img, cv::Rect(480, 80, 80, 80), cv::Scalar(30), cv::FILLED);
    cv::rectangle(img, cv::Rect(560, 80, 80, 80), cv::Scalar(120), cv::FILLED);
    // Row 1: rectangles, discs, a thin-line cross, a Y-junction.
    cv::rectangle(img, cv::Rect(0, 160, 160, 160), cv::Scalar(215), cv::FILLED);
    cv::rectangle(img, cv::Rect(20, 180, 50, 40), cv::Scalar(30), cv::FILLED);
    cv::rectangle(img, cv::Rect(90, 230, 45, 70), cv::Scalar(60), cv::FILLED);
    cv::rectangle(img, cv::Rect(160, 160, 160, 160), cv::Scalar(200), cv::FILLED);
    cv::circle(img, cv::Point(200, 200), 18, cv::Scalar(20), cv::FILLED, cv::LINE_AA);
    cv::circle(img, cv::Point(270, 270), 6, cv::Scalar(30), cv::FILLED, cv::LINE_AA);
    cv::circle(img, cv::Point(210, 280), 3, cv::Scalar(40), cv::FILLED, cv::LINE_AA);
    cv::rectangle(img, cv::Rect(320, 160, 160, 160), cv::Scalar(220), cv::FILLED);
    cv::line(img, cv::Point(330, 240), cv::Point(470, 240), cv::Scalar(30), 2, cv::LINE_AA);
    cv::line(img, cv::Point(400, 170), cv::Point(400, 310), cv::Scalar(30), 2, cv::LINE_AA);
    {
        const cv::Point c(560, 240);
        std::vector<cv::Point> a = {c, {560, 160}, {480, 160}, {480, 286}};
        std::vector<cv::Point> b2 = {c, {480, 286}, {480, 320}, {640, 320}, {640, 286}};
        cv::rectangle(img, cv::Rect(480, 160, 160, 160), cv::Scalar(200), cv::FILLED);
        cv::fillPoly(img, std::vector<std::vector<cv::Point>>{a}, cv::Scalar(40), cv::LINE_AA);
        cv::fillPoly(img, std::vector<std::vector<cv::Point>>{b2}, cv::Scalar(120), cv::LINE_AA);
    }
    // Row 2 (left half): stripes; the rest stays blobs.
    for (int i = 0; i < 8; ++i)
        cv::rectangle(img, cv::Rect(8 + 18 * i, 340, 9, 120), cv::Scalar(30), cv::FILLED);
    cv::Mat f;
    img.convertTo(f, CV_64F);
    return finish(f, 0.8, 2.0, seed + 1);
}

// ---------------------------------------------------------------------------------------------
// A board foreshortened by an affine map, as on a surface seen at a grazing angle: squares of
// long_px turned by skew_deg in the surface, compressed to short_px / long_px along the image's
// x axis (the grazing direction), the whole turned by rot_deg in the image, the board's centre at
// the image centre plus (dx, dy). skew 0: short_px x long_px rectangles; otherwise
// parallelograms, narrower and sharper-angled the larger the skew (up to 45 deg).
inline Board foreshortened_board(cv::Size size, double short_px, double long_px, double rot_deg,
                                 double dx, double dy, double skew_deg = 0) {
    Board b;
    const cv::Matx22d sk(std::cos(skew_deg * CV_PI / 180), -std::sin(skew_deg * CV_PI / 180),
                         std::sin(skew_deg * CV_PI / 180), std::cos(skew_deg * CV_PI / 180));
    const cv::Matx22d ro(std::cos(rot_deg * CV_PI / 180), -std::sin(rot_deg * CV_PI / 180),
                         std::sin(rot_deg * CV_PI / 180), std::cos(rot_deg * CV_PI / 180));
    const cv::Matx22d A = ro * cv::Matx22d(short_px, 0, 0, long_px) * sk;
    // Enough squares to cover the image whatever the angles.
    const double diag = std::hypot(size.width, size.height);
    const double su = std::hypot(A(0, 0), A(1, 0)), sv = std::hypot(A(0, 1), A(1, 1));
    const double sin_uv =
        std::fabs(A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0)) / (su * sv);  // sine between u and v
    b.nx = static_cast<int>(std::ceil(1.2 * diag / (su * sin_uv))) + 2;
    b.ny = static_cast<int>(std::ceil(1.2 * diag / (sv * sin_uv))) + 2;
    const double cx = (size.width - 1) / 2.0 + dx, cy = (size.height - 1) / 2.0 + dy;
    const cv::Vec2d t = cv::Vec2d(cx, cy) - A * cv::Vec2d(b.nx / 2.0, b.ny / 2.0);
    b.H = cv::Matx33d(A(0, 0), A(0, 1), t[0], A(1, 0), A(1, 1), t[1], 0, 0, 1);
    return b;
}

// The narrowest width of a square of b (at board point (u, v)) in the image: its area over its
// longest side, the distance between its two farthest-apart parallel sides' ... i.e. the smaller
// of the two distances between opposite sides [px].
inline double square_width_px(const Board& b, double u, double v) {
    const cv::Point2d o = apply(b.H, u, v), pu = apply(b.H, u + 1, v) - o,
                      pv = apply(b.H, u, v + 1) - o;
    const double area = std::fabs(pu.x * pv.y - pu.y * pv.x);
    return area / std::max(std::hypot(pu.x, pu.y), std::hypot(pv.x, pv.y));
}

}  // namespace skincap::core::xtest
