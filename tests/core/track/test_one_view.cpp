// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/one_view.hpp"

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include "test_rig.hpp"

namespace skincap::core {
namespace {

using test::test_rig;

cv::Point2f project(const StereoCalibration& c, int view, const cv::Point3d& X) {
    std::vector<cv::Point2d> out;
    project_points(c, view, {X}, out);
    return cv::Point2f(static_cast<float>(out[0].x), static_cast<float>(out[0].y));
}

// A grid of 20 mm squares on a cylinder of radius 40 mm (axis vertical, front 1 m from the left
// camera, between the two cameras), cols around the cylinder, rows along it.
constexpr int kCols = 5, kRows = 7;
constexpr double kSquareMm = 20, kRadiusMm = 40;
int idx(int col, int row) {
    return row * kCols + col;
}

struct Motion {
    double stretch_u = 1, stretch_v = 1;  // arc and axial stretch of the fabric
    double radius_scale = 1;              // the cylinder swells or flattens
    cv::Vec3d rvec{0, 0, 0};              // then a rigid motion about the cylinder's centre
    cv::Vec3d t_mm{0, 0, 0};
};

std::vector<cv::Point3d> grid(const Motion& m) {
    const cv::Point3d centre(75, 0, 1000 + kRadiusMm);
    cv::Mat Rm;
    cv::Rodrigues(m.rvec, Rm);
    const cv::Matx33d R(Rm);
    const double radius = kRadiusMm * m.radius_scale;
    std::vector<cv::Point3d> out(kCols * kRows);
    for (int r = 0; r < kRows; ++r)
        for (int c = 0; c < kCols; ++c) {
            const double theta = (c - kCols / 2) * kSquareMm * m.stretch_u / radius;
            const cv::Vec3d local(radius * std::sin(theta),
                                  (r - kRows / 2) * kSquareMm * m.stretch_v,
                                  -radius * std::cos(theta));
            const cv::Vec3d p = R * local + m.t_mm;
            out[idx(c, r)] = centre + cv::Point3d(p[0], p[1], p[2]);
        }
    return out;
}

struct Built {
    OneViewProblem problem;
    std::vector<int> hidden;  // unknown i is grid vertex hidden[i]
};

// Vertices `hidden` are seen only in `view` in the current frame: their rays come from the current
// positions (with pixel noise), their depths start at the previous frame's positions, and each edge
// keeps its previous length. The others are triangulated (the current positions, with noise).
// diagonals: the quads' diagonals join the edges too (the paper's triangles).
Built build(const StereoCalibration& calib, int view, const std::vector<cv::Point3d>& prev,
            const std::vector<cv::Point3d>& cur, const std::vector<int>& hidden,
            bool diagonals = false, double px_sigma = 0, double fixed_sigma_mm = 0,
            uint64_t seed = 1, double bend_weight = 0) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> px_noise(0, px_sigma > 0 ? px_sigma : 1);
    std::normal_distribution<double> mm_noise(0, fixed_sigma_mm > 0 ? fixed_sigma_mm : 1);
    Built b;
    b.hidden = hidden;
    std::vector<int> unknown_of(cur.size(), -1), fixed_of(cur.size(), -1);
    for (size_t i = 0; i < hidden.size(); ++i) {
        const int v = hidden[i];
        unknown_of[v] = static_cast<int>(i);
        cv::Point2f px = project(calib, view, cur[v]);
        if (px_sigma > 0) {
            px.x += static_cast<float>(px_noise(rng));
            px.y += static_cast<float>(px_noise(rng));
        }
        auto ray = ray_of(calib, view, px);
        EXPECT_TRUE(ray.ok());
        b.problem.unknowns.push_back({*ray, depth_along(*ray, prev[v])});
    }
    auto add = [&](int v, int w) {
        if (unknown_of[v] < 0)
            std::swap(v, w);
        if (unknown_of[v] < 0)
            return;  // both triangulated
        const double len = cv::norm(prev[v] - prev[w]);
        if (unknown_of[w] >= 0) {
            b.problem.edges.push_back({unknown_of[v], unknown_of[w], false, len});
            return;
        }
        if (fixed_of[w] < 0) {
            fixed_of[w] = static_cast<int>(b.problem.fixed_mm.size());
            cv::Point3d p = cur[w];
            if (fixed_sigma_mm > 0)
                p += cv::Point3d(mm_noise(rng), mm_noise(rng), mm_noise(rng));
            b.problem.fixed_mm.push_back(p);
        }
        b.problem.edges.push_back({unknown_of[v], fixed_of[w], true, len});
    };
    for (int r = 0; r < kRows; ++r)
        for (int c = 0; c < kCols; ++c) {
            if (c + 1 < kCols)
                add(idx(c, r), idx(c + 1, r));
            if (r + 1 < kRows)
                add(idx(c, r), idx(c, r + 1));
            if (diagonals && c + 1 < kCols && r + 1 < kRows) {
                add(idx(c, r), idx(c + 1, r + 1));
                add(idx(c + 1, r), idx(c, r + 1));
            }
        }
    // Bends: every three consecutive vertices of a row or column with one hidden or more, the
    // target their second difference in the previous frame.
    auto bend = [&](int a, int m, int c) {
        const int t[3] = {a, m, c};
        if (unknown_of[a] < 0 && unknown_of[m] < 0 && unknown_of[c] < 0)
            return;
        OneViewBend bd;
        bd.weight = bend_weight;
        const cv::Point3d tgt = prev[a] - 2.0 * prev[m] + prev[c];
        bd.target_mm = cv::Vec3d(tgt.x, tgt.y, tgt.z);
        for (int q = 0; q < 3; ++q) {
            bd.fixed[q] = unknown_of[t[q]] < 0;
            if (!bd.fixed[q]) {
                bd.idx[q] = unknown_of[t[q]];
                continue;
            }
            if (fixed_of[t[q]] < 0) {
                fixed_of[t[q]] = static_cast<int>(b.problem.fixed_mm.size());
                cv::Point3d p = cur[t[q]];
                if (fixed_sigma_mm > 0)
                    p += cv::Point3d(mm_noise(rng), mm_noise(rng), mm_noise(rng));
                b.problem.fixed_mm.push_back(p);
            }
            bd.idx[q] = fixed_of[t[q]];
        }
        b.problem.bends.push_back(bd);
    };
    if (bend_weight > 0)
        for (int r = 0; r < kRows; ++r)
            for (int c = 0; c < kCols; ++c) {
                if (c + 2 < kCols)
                    bend(idx(c, r), idx(c + 1, r), idx(c + 2, r));
                if (r + 2 < kRows)
                    bend(idx(c, r), idx(c, r + 1), idx(c, r + 2));
            }
    return b;
}

double worst_error_mm(const Built& b, const OneViewSolution& s,
                      const std::vector<cv::Point3d>& cur) {
    double worst = 0;
    for (size_t i = 0; i < b.hidden.size(); ++i)
        worst = std::max(worst, cv::norm(s.points_mm[i] - cur[b.hidden[i]]));
    return worst;
}

// A patch of w x h vertices with its lower-left corner at (c0, r0).
std::vector<int> patch(int c0, int r0, int w, int h) {
    std::vector<int> out;
    for (int r = r0; r < r0 + h; ++r)
        for (int c = c0; c < c0 + w; ++c)
            out.push_back(idx(c, r));
    return out;
}

Motion rigid() {
    Motion m;
    m.rvec = cv::Vec3d(0.02, 0.03, -0.01);
    m.t_mm = cv::Vec3d(2, -1.5, 3);
    return m;
}

TEST(OneView, RayOfPassesThroughThePointInBothViews) {
    const StereoCalibration c = test_rig();
    const cv::Point3d X(40, -30, 1020);
    for (int view = 0; view < 2; ++view) {
        auto ray = ray_of(c, view, project(c, view, X));
        ASSERT_TRUE(ray.ok());
        EXPECT_NEAR(cv::norm(ray->dir), 1.0, 1e-12);
        const double lambda = depth_along(*ray, X);
        EXPECT_GT(lambda, 900);
        const cv::Point3d q = ray->origin_mm + lambda * cv::Point3d(ray->dir);
        // float pixels: 1e-4 px is ~0.04 um at 1 m.
        EXPECT_LT(cv::norm(q - X), 1e-3) << "view " << view;
    }
    auto right = ray_of(c, 1, project(c, 1, X));
    const cv::Vec3d centre = -(c.R.t() * c.T_mm);
    EXPECT_LT(
        cv::norm(cv::Vec3d(right->origin_mm.x, right->origin_mm.y, right->origin_mm.z) - centre),
        1e-9);
    EXPECT_FALSE(ray_of(c, 2, {1, 1}).ok());
    EXPECT_FALSE(ray_of(c, 0, {NAN, 1}).ok());
}

TEST(OneView, RigidMotionIsRecoveredExactly) {
    // Distances are kept exactly by a rigid motion: the depths are the true ones, to rounding.
    const StereoCalibration c = test_rig();
    const auto prev = grid({}), cur = grid(rigid());
    for (int view = 0; view < 2; ++view) {
        for (const auto& hidden : {std::vector<int>{idx(2, 3)}, std::vector<int>{idx(0, 0)},
                                   patch(1, 2, 3, 3), patch(0, 1, 5, 2)}) {
            // The 5x2 strip across the whole width hangs on vertical edges only, and this motion's
            // 0.02 rad tilt about x makes those edges square to the rays of the row at y = -20 mm:
            // moving that row along its rays changes no length to first order, the minimum is
            // singular (f ~ delta^4) and Newton converges linearly there (by 2/3 a step).
            const bool strip = hidden.size() == 10;
            const Built b = build(c, view, prev, cur, hidden);
            auto s = solve_one_view(b.problem);
            ASSERT_TRUE(s.ok()) << s.error().message;
            EXPECT_TRUE(s->converged);
            EXPECT_LE(s->iterations, strip ? 20 : 6) << "view " << view;
            EXPECT_LT(worst_error_mm(b, *s, cur), 1e-3);
            EXPECT_LT(s->rms_residual_mm, 1e-4);
            for (double l : s->lambda)
                EXPECT_GT(l, 0);
        }
    }
}

// The figures of the deformed cases are printed (and bounded a little above what they measure).
struct Stats {
    double worst_mm = 0, sum_mm = 0;
    int count = 0, max_iterations = 0, not_converged = 0;
    void add(const Built& b, const OneViewSolution& s, const std::vector<cv::Point3d>& cur) {
        for (size_t i = 0; i < b.hidden.size(); ++i) {
            const double e = cv::norm(s.points_mm[i] - cur[b.hidden[i]]);
            worst_mm = std::max(worst_mm, e);
            sum_mm += e;
            ++count;
        }
        max_iterations = std::max(max_iterations, s.iterations);
        not_converged += s.converged ? 0 : 1;
    }
    double mean_mm() const { return sum_mm / std::max(count, 1); }
    void print(const char* what) const {
        std::printf(
            "[one_view] %-44s mean %.3f mm, worst %.3f mm, max iterations %d, %d not "
            "converged\n",
            what, sum_mm / std::max(count, 1), worst_mm, max_iterations, not_converged);
    }
};

// Random deformations (seeded): stretch up to max_stretch along and around the cylinder, the
// radius changes by up to the same fraction, a rigid motion of up to ~2 degrees and 4 mm, and a
// random hidden point or patch seen in a random view.
Stats random_trials(double max_stretch, bool diagonals, double px_sigma, double fixed_sigma_mm,
                    bool patches, uint64_t seed, const OneViewParams& params = {},
                    double bend_weight = 0) {
    const StereoCalibration c = test_rig();
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> unit(-1, 1);
    Stats st;
    for (int trial = 0; trial < 200; ++trial) {
        Motion m;
        m.stretch_u = 1 + max_stretch * unit(rng);
        m.stretch_v = 1 + max_stretch * unit(rng);
        m.radius_scale = 1 + max_stretch * unit(rng);
        m.rvec = cv::Vec3d(unit(rng), unit(rng), unit(rng)) * 0.035;
        m.t_mm = cv::Vec3d(unit(rng), unit(rng), unit(rng)) * 4;
        const auto prev = grid({}), cur = grid(m);
        const int view = static_cast<int>(rng() % 2);
        std::vector<int> hidden;
        if (patches) {
            const int w = 1 + static_cast<int>(rng() % 3), h = 1 + static_cast<int>(rng() % 3);
            hidden = patch(1 + static_cast<int>(rng() % (kCols - 1 - w)),
                           1 + static_cast<int>(rng() % (kRows - 1 - h)), w, h);
        } else {
            hidden = {idx(static_cast<int>(rng() % kCols), static_cast<int>(rng() % kRows))};
        }
        const Built b = build(c, view, prev, cur, hidden, diagonals, px_sigma, fixed_sigma_mm,
                              seed * 1000 + static_cast<uint64_t>(trial), bend_weight);
        auto s = solve_one_view(b.problem, params);
        EXPECT_TRUE(s.ok()) << s.error().message;
        if (s.ok())
            st.add(b, *s, cur);
    }
    return st;
}

// Measured (200 seeded trials each; see the printed lines): the error is almost all along the ray.
// Where an edge is nearly square to the ray (the part of the surface that faces the camera), a
// length error dL moves the depth by dL / cos(edge, ray), up to sqrt(2 L dL) where square: the
// fabric's stretch between the frames, not the solver, sets the error.
TEST(OneView, SmallDeformationSinglePoint) {
    // 1 %: mean 0.17 mm, worst 0.65 mm, at most 6 iterations.
    const Stats st = random_trials(0.01, false, 0, 0, false, 11);
    st.print("1% stretch, single point, 4-neighbours");
    EXPECT_EQ(st.not_converged, 0);
    EXPECT_LE(st.max_iterations, 8);
    EXPECT_LT(st.mean_mm(), 0.25);
    EXPECT_LT(st.worst_mm, 1.0);
}

TEST(OneView, SmallDeformationPatches) {
    // 1 %, patches of 1 to 3x3: mean 0.25 mm, worst 1.2 mm (4-neighbours) / 1.4 mm (with the
    // diagonals, which lie in the same tangent plane and so barely help), at most 7 iterations.
    const Stats st4 = random_trials(0.01, false, 0, 0, true, 12);
    st4.print("1% stretch, patches up to 3x3, 4-neighbours");
    const Stats st8 = random_trials(0.01, true, 0, 0, true, 12);
    st8.print("1% stretch, patches up to 3x3, + diagonals");
    for (const Stats* st : {&st4, &st8}) {
        EXPECT_EQ(st->not_converged, 0);
        EXPECT_LE(st->max_iterations, 10);
        EXPECT_LT(st->mean_mm(), 0.35);
        EXPECT_LT(st->worst_mm, 2.0);
    }
}

TEST(OneView, FivePercentStretch) {
    // 5 %: single points mean 0.78 mm, worst 6.2 mm; patches mean 1.3 mm, worst 5.8 mm; at most 10
    // iterations.
    const Stats single = random_trials(0.05, false, 0, 0, false, 13);
    single.print("5% stretch, single point, 4-neighbours");
    const Stats st = random_trials(0.05, true, 0, 0, true, 13);
    st.print("5% stretch, patches up to 3x3, + diagonals");
    for (const Stats* s : {&single, &st}) {
        EXPECT_EQ(s->not_converged, 0);
        EXPECT_LE(s->max_iterations, 12);
        EXPECT_LT(s->mean_mm(), 1.6);
        EXPECT_LT(s->worst_mm, 8.0);
    }
}

TEST(OneView, ImageNoiseOnTheRays) {
    // 0.3 px on every one-view ray and 0.1 mm on the triangulated corners, 1% stretch: single
    // points mean 0.30 mm, worst 1.1 mm; patches mean 0.37 mm, worst 1.8 mm.
    const Stats single = random_trials(0.01, false, 0.3, 0.1, false, 14);
    single.print("0.3 px + 0.1 mm noise, 1% stretch, single point");
    const Stats st = random_trials(0.01, true, 0.3, 0.1, true, 14);
    st.print("0.3 px + 0.1 mm noise, 1% stretch, patches, + diag");
    for (const Stats* s : {&single, &st}) {
        EXPECT_EQ(s->not_converged, 0);
        EXPECT_LE(s->max_iterations, 10);
        EXPECT_LT(s->mean_mm(), 0.5);
        EXPECT_LT(s->worst_mm, 2.5);
    }
}

// The bending terms (OneViewBend, the tracker's default) against the paper's edges alone, on the
// same seeded trials: where the surface faces the camera the lengths leave the depth free to first
// order, the second differences do not.
TEST(OneView, BendsPinTheDepthTheLengthsLeaveFree) {
    const Stats edges = random_trials(0.05, false, 0.3, 0.1, true, 15);
    edges.print("5% stretch + noise, patches, edges only");
    const Stats bends = random_trials(0.05, false, 0.3, 0.1, true, 15, {}, 0.3);
    bends.print("5% stretch + noise, patches, edges + bends");
    EXPECT_EQ(bends.not_converged, 0);
    EXPECT_LE(bends.max_iterations, 10);
    EXPECT_LT(bends.mean_mm(), 0.5 * edges.mean_mm());
    EXPECT_LT(bends.worst_mm, 0.5 * edges.worst_mm);
}

TEST(OneView, RejectsBadBends) {
    OneViewProblem p;
    p.unknowns.push_back({ViewRay{{0, 0, 0}, {0, 0, 1}}, 1000});
    p.fixed_mm = {{-20, 0, 1000}, {20, 0, 1000}};
    p.edges = {{0, 0, true, 20}, {0, 1, true, 20}};
    OneViewBend b;
    b.idx[0] = 0, b.idx[1] = 0, b.idx[2] = 1;
    b.fixed[0] = true, b.fixed[2] = true;
    p.bends = {b};
    ASSERT_TRUE(solve_one_view(p).ok());
    p.bends[0].idx[2] = 2;  // no such fixed point
    auto r = solve_one_view(p);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("bend 0"), std::string::npos) << r.error().message;
    p.bends[0].idx[2] = 1;
    p.bends[0].fixed[1] = true;  // nothing left to solve for
    r = solve_one_view(p);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("no unknown"), std::string::npos) << r.error().message;
    p.bends[0].fixed[1] = false;
    p.bends[0].weight = std::nan("");
    EXPECT_FALSE(solve_one_view(p).ok());
}

TEST(OneView, LeavesASaddleAlongItsNegativeCurvature) {
    // The start sits exactly between the two depths where the ray meets both spheres: the gradient
    // is zero there and f has a maximum along the ray. The solver must leave it for a root.
    OneViewProblem p;
    p.unknowns.push_back({ViewRay{{0, 0, 0}, {0, 0, 1}}, 1000});
    p.fixed_mm = {{-10, 0, 1000}, {10, 0, 1000}};
    p.edges = {{0, 0, true, 20}, {0, 1, true, 20}};
    auto s = solve_one_view(p);
    ASSERT_TRUE(s.ok());
    EXPECT_TRUE(s->converged);
    EXPECT_NEAR(std::abs(s->lambda[0] - 1000), std::sqrt(300.0), 1e-6);
    EXPECT_LT(s->rms_residual_mm, 1e-6);
}

TEST(OneView, DepthsStayPositive) {
    // Both fixed points behind the camera: f decreases all the way to negative depths. The depth
    // must stay in front of the camera, and the solver must not claim to have converged.
    OneViewProblem p;
    p.unknowns.push_back({ViewRay{{0, 0, 0}, {0, 0, 1}}, 30});
    p.fixed_mm = {{0, 0, -50}, {10, 0, -50}};
    p.edges = {{0, 0, true, 20}, {0, 1, true, 20}};
    auto s = solve_one_view(p);
    ASSERT_TRUE(s.ok());
    EXPECT_GT(s->lambda[0], 0);
    EXPECT_FALSE(s->converged);
}

TEST(OneView, NonUnitDirectionScalesLambda) {
    const StereoCalibration c = test_rig();
    const auto prev = grid({}), cur = grid(rigid());
    Built b = build(c, 0, prev, cur, patch(1, 2, 2, 2));
    auto unit = solve_one_view(b.problem);
    for (auto& u : b.problem.unknowns) {
        u.ray.dir *= 2;
        u.lambda0 /= 2;
    }
    auto twice = solve_one_view(b.problem);
    ASSERT_TRUE(unit.ok() && twice.ok());
    for (size_t i = 0; i < unit->lambda.size(); ++i) {
        EXPECT_NEAR(twice->lambda[i] * 2, unit->lambda[i], 1e-6);
        EXPECT_LT(cv::norm(twice->points_mm[i] - unit->points_mm[i]), 1e-6);
    }
}

void expect_invalid(const OneViewProblem& p, const std::string& needle) {
    auto s = solve_one_view(p);
    ASSERT_FALSE(s.ok()) << "expected an error naming '" << needle << "'";
    EXPECT_EQ(s.error().code, Errc::invalid_argument);
    EXPECT_NE(s.error().message.find(needle), std::string::npos) << s.error().message;
}

TEST(OneView, DegenerateProblemsAreErrors) {
    OneViewProblem good;
    good.unknowns = {{ViewRay{{0, 0, 0}, {0, 0, 1}}, 1000},
                     {ViewRay{{0, 0, 0}, {0.02, 0, 1}}, 1000}};
    good.fixed_mm = {{-20, 0, 1000}, {0, 20, 1000}};
    good.edges = {{0, 1, false, 20}, {0, 0, true, 20}, {1, 1, true, 28}};
    ASSERT_TRUE(solve_one_view(good).ok());

    OneViewProblem p = good;
    p.edges.pop_back();  // unknown 1 keeps one edge
    expect_invalid(p, "unknown 1 has 1 edge");
    p.edges.clear();
    expect_invalid(p, "unknown 0 has 0 edge");

    p = good;
    p.unknowns[1].ray.origin_mm.x = NAN;
    expect_invalid(p, "unknown 1: ray not finite");
    p = good;
    p.unknowns[0].ray.dir = {0, 0, 0};
    expect_invalid(p, "unknown 0: ray direction is zero");
    p = good;
    p.unknowns[0].lambda0 = -5;
    expect_invalid(p, "unknown 0: lambda0");
    p = good;
    p.unknowns[0].lambda0 = INFINITY;
    expect_invalid(p, "unknown 0: lambda0");
    p = good;
    p.fixed_mm[1].z = NAN;
    expect_invalid(p, "fixed point 1");
    p = good;
    p.edges[2].b = 2;
    expect_invalid(p, "edge 2: b out of range of fixed");
    p = good;
    p.edges[0].b = 0;
    expect_invalid(p, "edge 0: joins unknown 0 to itself");
    p = good;
    p.edges[1].a = 7;
    expect_invalid(p, "edge 1: a out of range");
    p = good;
    p.edges[1].length_mm = 0;
    expect_invalid(p, "edge 1: length");
    p = good;
    p.edges[1].length_mm = NAN;
    expect_invalid(p, "edge 1: length");

    OneViewParams bad_params;
    bad_params.max_iterations = 0;
    EXPECT_FALSE(solve_one_view(good, bad_params).ok());

    auto empty = solve_one_view(OneViewProblem{});
    ASSERT_TRUE(empty.ok());
    EXPECT_TRUE(empty->lambda.empty());
    EXPECT_TRUE(empty->converged);
}

// A corner at the end of what is visible: one edge, to a valid corner whose grid line goes on
// through another. The edge alone leaves two depths (the sphere cuts the ray twice); the bend of
// the three (the line's curvature of the last frame) picks one and pins it.
TEST(OneView, OneEdgeAndABendToTwoFixedCornersPinTheDepth) {
    // A line of corners along x at 20 mm, bending back in z by 2 mm a square; the unknown is its
    // third corner, on a ray from a camera 1 m away, slanted so that the sphere cuts it twice.
    const cv::Point3d x0{0, 0, 1000}, x1{20, 0, 1002}, truth{40, 0, 1006};
    const cv::Point3d origin{-300, 0, 0};
    const cv::Vec3d dir = cv::normalize(cv::Vec3d(truth - origin));
    OneViewProblem p;
    p.unknowns.push_back({ViewRay{origin, dir}, cv::norm(truth - origin) + 8.0});
    p.fixed_mm = {x1, x0};
    p.edges = {{0, 0, true, cv::norm(truth - x1)}};
    OneViewBend b;
    b.idx[0] = 0, b.idx[1] = 0, b.idx[2] = 1;  // (unknown, x1, x0)
    b.fixed[1] = true, b.fixed[2] = true;
    const cv::Point3d second = truth - 2.0 * x1 + x0;
    b.target_mm = cv::Vec3d(second.x, second.y, second.z);
    b.weight = 0.3;
    p.bends = {b};
    auto s = solve_one_view(p);
    ASSERT_TRUE(s.ok()) << s.error().message;
    EXPECT_TRUE(s->converged);
    EXPECT_LT(cv::norm(s->points_mm[0] - truth), 1e-6);
    // The bend decides between the two roots: started past the far one, it still comes back.
    p.unknowns[0].lambda0 = cv::norm(truth - origin) + 40.0;
    s = solve_one_view(p);
    ASSERT_TRUE(s.ok());
    EXPECT_LT(cv::norm(s->points_mm[0] - truth), 1e-6);
    // Without the bend's weight, or with a second unknown in it, one edge is not enough.
    p.bends[0].weight = 0;
    expect_invalid(p, "unknown 0 has 1 edge");
    p.bends[0].weight = 0.3;
    p.unknowns.push_back({ViewRay{{0, 0, 0}, {0, 0, 1}}, 1000});
    p.edges.push_back({1, 1, true, 20});
    p.edges.push_back({1, 0, true, 20});
    p.bends[0].fixed[2] = false, p.bends[0].idx[2] = 1;
    expect_invalid(p, "unknown 0 has 1 edge");
}

TEST(OneView, Deterministic) {
    const StereoCalibration c = test_rig();
    Motion m = rigid();
    m.stretch_u = 1.03;
    const Built b = build(c, 1, grid({}), grid(m), patch(1, 1, 3, 3), true, 0.3, 0.1, 5);
    auto s1 = solve_one_view(b.problem);
    auto s2 = solve_one_view(b.problem);
    ASSERT_TRUE(s1.ok() && s2.ok());
    EXPECT_EQ(s1->lambda, s2->lambda);
    EXPECT_EQ(s1->iterations, s2->iterations);
}

}  // namespace
}  // namespace skincap::core
