// SPDX-License-Identifier: Apache-2.0
// Overlays (core/sim/overlay.hpp): the growth marks are drawn at the vertices that joined the
// lattice or came back to state 0 and nowhere else, the legend is in the top-left corner with its
// counts, and the growth follows from two frames' states.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "skincap/core/sim/overlay.hpp"

namespace {

using namespace skincap::core;

struct Grid {
    MeshTopology topo;
    std::vector<cv::Point2f> px;
};

// A 5 x 4 lattice, 40 px apart, away from the legend's corner.
Grid grid() {
    std::vector<cv::Point2i> uv;
    for (int v = 0; v < 4; ++v)
        for (int u = 0; u < 5; ++u)
            uv.emplace_back(u, v);
    Grid g{MeshTopology::from_grid(uv), {}};
    for (const cv::Point2i& p : g.topo.grid_uv)
        g.px.emplace_back(float(320 + 40 * p.x), float(240 + 40 * p.y));
    return g;
}

bool magenta(const cv::Vec3b& c) {
    return c[0] > 180 && c[1] < 90 && c[2] > 180;
}
bool white(const cv::Vec3b& c) {
    return c[0] > 180 && c[1] > 180 && c[2] > 180;
}

// The pixel at distance d from p along the diagonal (clear of the lattice's edges).
cv::Vec3b at(const cv::Mat& bgr, cv::Point2f p, double d) {
    const int o = int(std::lround(d / std::sqrt(2.0)));
    return bgr.at<cv::Vec3b>(int(p.y) + o, int(p.x) + o);
}

TEST(Overlay, GrowthMarksAtTheirVerticesOnly) {
    const Grid g = grid();
    const size_t n = g.px.size();
    const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(100));
    const std::vector<uint8_t> found(n, 1);
    std::vector<VertexState> st(n, VertexState::triangulated);
    st[3] = VertexState::lost;
    st[4] = VertexState::interpolated;
    OverlayOptions o;
    o.legend = false;
    o.dot_px = 6;  // joined ring at 15.6 px (4 px thick), back ring at 8 px (2 px thick)
    o.joined.assign(n, 0);
    o.back_to_0.assign(n, 0);
    o.joined[7] = o.joined[18] = 1;
    o.back_to_0[11] = 1;
    cv::Mat bgr;
    OverlayCounts c;
    EXPECT_TRUE(draw_overlay(grey, g.topo, g.px, found, st, o, bgr, &c).empty());
    EXPECT_EQ(c.joined, 2u);
    EXPECT_EQ(c.back_to_0, 1u);
    EXPECT_EQ(c.state[0], uint32_t(n - 2));
    EXPECT_EQ(c.state[3], 1u);
    for (size_t i = 0; i < n; ++i) {
        SCOPED_TRACE("vertex " + std::to_string(i));
        EXPECT_EQ(magenta(at(bgr, g.px[i], 15.6)), o.joined[i] != 0);
        EXPECT_EQ(white(at(bgr, g.px[i], 8)), o.back_to_0[i] != 0);
        EXPECT_EQ(bgr.at<cv::Vec3b>(cv::Point(g.px[i])), [&] {
            const cv::Scalar s = state_colour(st[i]);
            return cv::Vec3b(uchar(s[0]), uchar(s[1]), uchar(s[2]));
        }());
    }
    // No magenta anywhere but within the joined rings.
    for (int y = 0; y < bgr.rows; ++y)
        for (int x = 0; x < bgr.cols; ++x) {
            if (!magenta(bgr.at<cv::Vec3b>(y, x)))
                continue;
            const double d7 = cv::norm(cv::Point2f(float(x), float(y)) - g.px[7]);
            const double d18 = cv::norm(cv::Point2f(float(x), float(y)) - g.px[18]);
            EXPECT_LT(std::min(d7, d18), 19) << "magenta at " << x << "," << y;
        }
    // Without marks: the plain overlay, no magenta, no ring.
    cv::Mat plain;
    OverlayOptions none = o;
    none.joined.clear();
    none.back_to_0.clear();
    draw_overlay(grey, g.topo, g.px, found, st, none, plain);
    EXPECT_FALSE(magenta(at(plain, g.px[7], 15.6)));
    EXPECT_FALSE(white(at(plain, g.px[11], 8)));
}

TEST(Overlay, LegendInTheTopLeftCornerWithTheStateColours) {
    const Grid g = grid();
    const size_t n = g.px.size();
    const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(100));
    const std::vector<uint8_t> found(n, 1);
    std::vector<VertexState> st(n, VertexState::triangulated);
    st[0] = VertexState::one_view;
    st[1] = VertexState::interpolated;
    st[2] = VertexState::lost;
    OverlayOptions o;
    o.joined.assign(n, 0);
    o.joined[5] = 1;
    o.title = "frame 7, left";
    cv::Mat with, without;
    const cv::Rect box = draw_overlay(grey, g.topo, g.px, found, st, o, with);
    o.legend = false;
    draw_overlay(grey, g.topo, g.px, found, st, o, without);
    ASSERT_FALSE(box.empty());
    EXPECT_LT(box.x, 20);
    EXPECT_LT(box.y, 20);
    EXPECT_LT(box.br().x, 320 - 20);  // clear of the lattice
    EXPECT_LT(box.br().y, 240 - 20);
    cv::Mat diff;
    cv::absdiff(with, without, diff);
    cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
    EXPECT_EQ(cv::countNonZero(diff), cv::countNonZero(diff(box)));  // only the box changed
    // Text (white) and the four state colours and the joined mark's magenta inside the box.
    int text = 0, mag = 0;
    std::array<int, kVertexStateCount> colour{};
    for (int y = box.y; y < box.br().y; ++y)
        for (int x = box.x; x < box.br().x; ++x) {
            const cv::Vec3b p = with.at<cv::Vec3b>(y, x);
            text += white(p);
            mag += magenta(p);
            for (int s = 0; s < kVertexStateCount; ++s) {
                const cv::Scalar c = state_colour(VertexState(s));
                colour[size_t(s)] +=
                    std::abs(p[0] - c[0]) + std::abs(p[1] - c[1]) + std::abs(p[2] - c[2]) < 10;
            }
        }
    EXPECT_GT(text, 200);
    EXPECT_GT(mag, 10);
    for (int s = 0; s < kVertexStateCount; ++s)
        EXPECT_GT(colour[size_t(s)], 5) << "state " << s;
    // A larger text makes a larger box.
    o.legend = true;
    o.legend_text_px = 28;
    cv::Mat big;
    const cv::Rect big_box = draw_overlay(grey, g.topo, g.px, found, st, o, big);
    EXPECT_GT(big_box.height, box.height);
}

TEST(Overlay, GrowthFromTwoFramesStates) {
    using S = VertexState;
    const std::vector<S> before = {S::triangulated, S::interpolated, S::triangulated};
    const std::vector<S> now = {S::triangulated, S::triangulated, S::one_view, S::triangulated,
                                S::lost};
    OverlayOptions o;
    overlay_growth(before, now, false, o);
    EXPECT_EQ(o.joined, (std::vector<uint8_t>{0, 0, 0, 1, 1}));
    EXPECT_EQ(o.back_to_0, (std::vector<uint8_t>{0, 1, 0, 0, 0}));
    overlay_growth({}, now, true, o);  // frame 0: the rest pose, nothing joined
    EXPECT_EQ(o.joined, std::vector<uint8_t>(5, 0));
    EXPECT_EQ(o.back_to_0, std::vector<uint8_t>(5, 0));
}

}  // namespace
