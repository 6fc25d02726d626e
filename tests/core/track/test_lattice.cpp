// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/lattice.hpp"

#include <cmath>
#include <map>
#include <random>

#include <gtest/gtest.h>

namespace skincap::core {
namespace {

struct Synthetic {
    std::vector<LatticePoint> pts;
    std::vector<cv::Point2i> truth;  // true grid coordinates, (INT_MIN, INT_MIN) for clutter
};

constexpr int kClutter = -1000000;

// A grid bent like a cylinder seen from the side (spacing shrinks towards the edges), stretched,
// rotated, with a hole, jitter and clutter points around it.
Synthetic make_grid(uint64_t seed, bool known_polarity, double rotation_rad, int clutter) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> jitter(0.f, 0.3f);
    Synthetic s;
    const int nu = 30, nv = 24;
    for (int v = 0; v < nv; ++v) {
        for (int u = 0; u < nu; ++u) {
            if (std::abs(u - 12) <= 1 && std::abs(v - 10) <= 1)
                continue;  // a hole
            // Cylinder: v wraps around, its image position is sin() of the angle.
            const double ang = (v - nv / 2.0 + 0.5) * 0.11;
            const double x = u * 38.0 * (1.0 + 0.004 * u), y = 420.0 * std::sin(ang);
            const double cr = std::cos(rotation_rad), sr = std::sin(rotation_rad);
            LatticePoint p;
            p.pos_px = cv::Point2f(float(700 + cr * (x - 550) - sr * y) + jitter(rng),
                                   float(540 + sr * (x - 550) + cr * y) + jitter(rng));
            p.polarity = known_polarity ? int8_t(((u + v) & 1) ? 1 : -1) : int8_t(0);
            s.pts.push_back(p);
            s.truth.push_back({u, v});
        }
    }
    std::uniform_real_distribution<float> ux(0, 1456), uy(0, 1088);
    for (int i = 0; i < clutter; ++i) {
        LatticePoint p;
        p.pos_px = {ux(rng), uy(rng)};
        // Keep clutter off the fabric's own corners (a clutter point on a corner is a corner).
        bool near = false;
        for (size_t k = 0; k < s.truth.size(); ++k)
            if (cv::norm(s.pts[k].pos_px - p.pos_px) < 15)
                near = true;
        if (near)
            continue;
        p.polarity = known_polarity ? int8_t(i & 1 ? 1 : -1) : int8_t(0);
        s.pts.push_back(p);
        s.truth.push_back({kClutter, kClutter});
    }
    return s;
}

// The lattice's (u,v) must equal a rotation of the true grid plus one offset, for every corner.
void expect_consistent(const Synthetic& s, const Lattice& l, size_t& linked_fabric) {
    linked_fabric = 0;
    std::map<std::tuple<int, int, int, int>, int> votes;  // (rotation, du, dv) -> count
    auto rot = [](int r, cv::Point2i p) {
        for (int k = 0; k < r; ++k)
            p = {-p.y, p.x};
        return p;
    };
    for (size_t i = 0; i < l.uv.size(); ++i) {
        const cv::Point2i t = s.truth[size_t(l.point[i])];
        ASSERT_NE(t.x, kClutter) << "clutter point linked into the lattice at " << l.uv[i];
        ++linked_fabric;
        for (int r = 0; r < 4; ++r) {
            const cv::Point2i d = rot(r, l.uv[i]) - t;
            ++votes[{r, d.x, d.y, 0}];
        }
    }
    int best = 0;
    for (const auto& [k, c] : votes)
        best = std::max(best, c);
    EXPECT_EQ(size_t(best), l.uv.size()) << "grid coordinates are not one rigid relabelling";
}

TEST(Lattice, LinksACurvedStretchedHoledGrid) {
    for (bool polarity : {true, false}) {
        for (double rot : {0.0, 0.5, 2.0}) {
            const Synthetic s = make_grid(11, polarity, rot, 0);
            auto l = build_lattice(s.pts, {});
            ASSERT_TRUE(l.ok()) << l.error().message;
            size_t linked = 0;
            expect_consistent(s, *l, linked);
            EXPECT_EQ(linked, s.pts.size()) << "polarity " << polarity << " rotation " << rot;
        }
    }
}

TEST(Lattice, RejectsClutter) {
    const Synthetic s = make_grid(5, true, 0.3, 150);
    auto l = build_lattice(s.pts, {});
    ASSERT_TRUE(l.ok()) << l.error().message;
    size_t linked = 0;
    expect_consistent(s, *l, linked);
    size_t fabric = 0;
    for (const auto& t : s.truth)
        fabric += t.x != kClutter;
    EXPECT_GE(double(linked), 0.98 * double(fabric));
    EXPECT_EQ(l->rejected, s.pts.size() - linked);
}

TEST(Lattice, NoFabricIsAnError) {
    std::vector<LatticePoint> few(5);
    auto r = build_lattice(few, {});
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("no fabric"), std::string::npos);
    EXPECT_EQ(rest_failure(r.error()), RestFailure::no_fabric);
    // Random points: nothing grid-like.
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<float> ux(0, 1456), uy(0, 1088);
    std::vector<LatticePoint> noise(300);
    for (auto& p : noise)
        p.pos_px = {ux(rng), uy(rng)}, p.polarity = int8_t(rng() & 1 ? 1 : -1);
    auto n = build_lattice(noise, {});
    if (n.ok()) {
        EXPECT_LT(n->uv.size(), 40u) << "random points should not make a large lattice";
    }
}

}  // namespace
}  // namespace skincap::core
