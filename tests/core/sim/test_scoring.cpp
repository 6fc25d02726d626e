// SPDX-License-Identifier: Apache-2.0
// The scorer's coverage by viewing angle and join delay (issue 16), and its wrap around a closed
// sleeve, on hand-made frames whose answers are counted by hand.
#include "skincap/core/sim/scoring.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

namespace skincap::core {
namespace {

// A row of corners (u = 0..n-1, v = 0) at 20 mm spacing, each with its viewing angle.
std::vector<GroundTruthCorner> row_truth(const std::vector<double>& angle_deg,
                                         const std::vector<bool>& seen) {
    std::vector<GroundTruthCorner> gt;
    for (size_t k = 0; k < angle_deg.size(); ++k) {
        GroundTruthCorner c;
        c.u = int(k);
        c.v = 0;
        c.pos_mm = cv::Point3d(20.0 * double(k), 0, 1000);
        c.vis_left = c.vis_right = seen[k];
        c.seen[0] = c.seen[1] = seen[k];
        c.angle_deg[0] = angle_deg[k];
        c.angle_deg[1] = angle_deg[k] * 0.5;  // the larger view decides
        gt.push_back(c);
    }
    return gt;
}

// A frame of the model: vertices at grid (u, 0) for each u in `uv`, at the truth's positions
// (offset by err_mm in z), in the given states.
MeshFrame model_frame(const std::vector<int>& uv, const std::vector<VertexState>& state,
                      double err_mm = 0) {
    std::vector<cv::Point2i> grid;
    for (int u : uv)
        grid.emplace_back(u, 0);
    MeshFrame f;
    f.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(grid));
    for (size_t i = 0; i < uv.size(); ++i)
        f.pos_mm.emplace_back(float(20.0 * uv[i]), 0.f, float(1000.0 + err_mm));
    f.state = state;
    return f;
}

constexpr VertexState S0 = VertexState::triangulated, S1 = VertexState::one_view,
                      S2 = VertexState::interpolated, S3 = VertexState::lost;

TEST(ScorerAngles, BinsByTheLargerViewAndCountsCornersTheModelDoesNotKnow) {
    // Corners at 10, 50, 65, 72 and 80 degrees (the last is not seen: beyond 75), and one at 30
    // that is hidden. The model knows u = 0..3 and 5.
    const auto gt = row_truth({10, 50, 65, 72, 80, 30}, {true, true, true, true, false, false});
    Scorer sc;
    ASSERT_TRUE(sc.begin(model_frame({0, 1, 2, 3, 5}, {S0, S0, S1, S2, S0}, 0.1), gt).ok());
    // Frame 1: u = 1 is lost, u = 3 is one-view; u = 2 is unknown (a model without it).
    sc.add(model_frame({0, 1, 3, 5}, {S0, S3, S1, S0}, 0.1), gt);
    const ScoreSummary s = sc.summary();
    const auto& b = s.by_angle;
    EXPECT_EQ(b[0].visible, 2u);  // u = 0, both frames
    EXPECT_EQ(b[1].visible, 2u);  // u = 1
    EXPECT_EQ(b[2].visible, 2u);  // u = 2
    EXPECT_EQ(b[3].visible, 2u);  // u = 3
    EXPECT_EQ(b[4].visible, 4u);  // <= 60: u = 0 and 1
    EXPECT_DOUBLE_EQ(b[0].mean_share(), 1.0);
    EXPECT_DOUBLE_EQ(b[1].mean_share(), 0.5);  // reported in frame 0, lost in frame 1
    EXPECT_DOUBLE_EQ(b[1].worst, 0.0);
    EXPECT_EQ(b[1].worst_frame, 1u);
    EXPECT_DOUBLE_EQ(b[2].mean_share(), 0.5);  // one view in frame 0, unknown in frame 1
    EXPECT_DOUBLE_EQ(b[2].state0_share(), 0.0);
    EXPECT_DOUBLE_EQ(b[3].mean_share(), 0.5);  // interpolated, then one view
    EXPECT_DOUBLE_EQ(b[4].mean_share(), 0.75);
    EXPECT_DOUBLE_EQ(b[4].worst, 0.5);
    // State-0 RMSE of the band: every state-0 vertex is 0.1 mm off.
    EXPECT_NEAR(b[0].rmse_mm(), 0.1, 1e-4);
    EXPECT_EQ(b[0].state0_scored, 2u);
    EXPECT_EQ(b[3].state0_scored, 0u);
}

// Whole X: of the corners seen, those whose four squares a ring detector can see in both views.
TEST(ScorerAngles, CountsTheCornersWithAWholeXInBothViews) {
    auto gt = row_truth({65, 66, 67, 72}, {true, true, true, true});
    gt[1].vis_right = false;  // its squares beyond it shrink under 8 px in the right view
    gt[3].vis_left = false;
    Scorer sc;
    ASSERT_TRUE(sc.begin(model_frame({0, 1, 2, 3}, {S0, S0, S2, S0}), gt).ok());
    const auto& b = sc.summary().by_angle;
    EXPECT_EQ(b[2].visible, 3u);
    EXPECT_EQ(b[2].whole_x, 2u);           // u = 0 and 2
    EXPECT_EQ(b[2].whole_x_reported, 1u);  // u = 2 is interpolated
    EXPECT_EQ(b[3].visible, 1u);
    EXPECT_EQ(b[3].whole_x, 0u);
    EXPECT_EQ(b[3].whole_x_reported, 0u);
    EXPECT_DOUBLE_EQ(b[2].whole_x_share(), 2.0 / 3.0);
    EXPECT_DOUBLE_EQ(b[2].whole_x_reported_share(), 0.5);
    EXPECT_DOUBLE_EQ(b[3].whole_x_share(), 0.0);
    EXPECT_DOUBLE_EQ(b[3].whole_x_reported_share(), 1.0);  // none to report
}

TEST(ScorerAngles, KeepsTheMissesWhenAsked) {
    // The same frames: misses are u = 3 interpolated in frame 0; u = 1 lost and u = 2 unknown in
    // frame 1. Not u = 4 (beyond 75) nor u = 5 (hidden).
    const auto gt = row_truth({10, 50, 65, 72, 80, 30}, {true, true, true, true, false, false});
    ScorerOptions opt;
    opt.keep_misses = true;
    Scorer sc(opt);
    ASSERT_TRUE(sc.begin(model_frame({0, 1, 2, 3, 5}, {S0, S0, S1, S2, S0}), gt).ok());
    sc.add(model_frame({0, 1, 3, 5}, {S0, S3, S1, S0}), gt);
    const auto& m = sc.misses();
    ASSERT_EQ(m.size(), 3u);
    EXPECT_EQ(m[0].frame, 0u);
    EXPECT_EQ(m[0].u, 3);
    EXPECT_EQ(m[0].state, S2);
    EXPECT_DOUBLE_EQ(m[0].angle_deg, 72.0);
    EXPECT_EQ(m[1].frame, 1u);
    EXPECT_EQ(m[1].u, 1);
    EXPECT_EQ(m[1].state, S3);
    EXPECT_EQ(m[2].u, 2);
    EXPECT_EQ(m[2].state, S3);  // no vertex stands for it
    // Not kept unless asked.
    Scorer plain;
    ASSERT_TRUE(plain.begin(model_frame({0, 1, 2, 3, 5}, {S0, S0, S1, S2, S0}), gt).ok());
    EXPECT_TRUE(plain.misses().empty());
}

TEST(ScorerAngles, KeepsTheErrorsOfMeasuredVerticesWhenAsked) {
    // States 0 and 1 are kept with their error and viewing angles; 2 and 3 are not.
    const auto gt = row_truth({10, 50, 65, 72}, {true, true, true, false});
    ScorerOptions opt;
    opt.keep_errors = true;
    Scorer sc(opt);
    ASSERT_TRUE(sc.begin(model_frame({0, 1, 2, 3}, {S0, S1, S2, S0}, 0.25), gt).ok());
    const auto& e = sc.errors();
    ASSERT_EQ(e.size(), 3u);
    EXPECT_EQ(e[0].u, 0);
    EXPECT_EQ(e[0].state, S0);
    EXPECT_NEAR(e[0].error_mm, 0.25, 1e-6);
    EXPECT_DOUBLE_EQ(e[0].angle_deg[0], 10.0);
    EXPECT_TRUE(e[0].seen);
    EXPECT_EQ(e[1].u, 1);
    EXPECT_EQ(e[1].state, S1);
    EXPECT_EQ(e[2].u, 3);
    EXPECT_FALSE(e[2].seen);
    Scorer plain;
    ASSERT_TRUE(plain.begin(model_frame({0, 1, 2, 3}, {S0, S1, S2, S0}, 0.25), gt).ok());
    EXPECT_TRUE(plain.errors().empty());
}

TEST(ScorerAngles, EstimatesBinnedByTheAngleOfTheirCornerSeenOrNot) {
    // Corners at 10, 65 and 80 degrees and one whose angle is unknown (a version-1 take); the
    // last two are not seen. Every vertex is 0.2 mm off.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const auto gt = row_truth({10, 65, 80, nan}, {true, true, false, false});
    Scorer sc;
    // (Frame 0 maps the model onto the truth by its state-0 vertices: u = 0.)
    ASSERT_TRUE(sc.begin(model_frame({0, 1, 2, 3}, {S0, S1, S2, S1}, 0.2), gt).ok());
    sc.add(model_frame({0, 1, 2, 3}, {S2, S0, S1, S3}, 0.2), gt);
    const auto& e = sc.summary().estimates_by_angle;
    EXPECT_EQ(e[0].count[0], 0u);  // <= 60: u = 0 in state 0, then in state 2
    EXPECT_EQ(e[0].count[1], 1u);
    EXPECT_EQ(e[1].count[0], 1u);  // 60-75: u = 1 in state 1; state 0 is not an estimate
    EXPECT_EQ(e[1].count[1], 0u);
    EXPECT_EQ(e[2].count[0], 2u);  // beyond 75 or unknown: u = 2 (frame 1), u = 3 (frame 0)
    EXPECT_EQ(e[2].count[1], 1u);  // u = 2 (frame 0); state 3 is not an estimate
    EXPECT_NEAR(e[0].rmse_mm(2), 0.2, 1e-4);
    EXPECT_NEAR(e[2].rmse_mm(1), 0.2, 1e-4);
    EXPECT_DOUBLE_EQ(e[1].rmse_mm(2), 0.0);  // none
}

TEST(ScorerAngles, JoinDelayCountsWaitsAndCornersThatLeaveUnreported) {
    // u = 0 seen throughout and reported from frame 0; u = 1 seen from frame 1, reported from
    // frame 3 (delay 2); u = 2 seen at frames 1..2, never reported (leaves: waited 2); u = 3 seen
    // from frame 2 and still waiting at the end (frames 2..4: waited 3); u = 4 at 70 deg: no join.
    const std::vector<double> ang{20, 20, 20, 20, 70};
    auto truth = [&](int f) {
        return row_truth(ang, {true, f >= 1, f == 1 || f == 2, f >= 2, true});
    };
    Scorer sc;
    ASSERT_TRUE(sc.begin(model_frame({0}, {S0}), truth(0)).ok());
    sc.add(model_frame({0}, {S0}), truth(1));
    sc.add(model_frame({0}, {S0}), truth(2));
    sc.add(model_frame({0, 1}, {S0, S0}), truth(3));
    sc.add(model_frame({0, 1}, {S0, S2}), truth(4));  // u = 1 lost again later: no new episode
    const ScoreSummary s = sc.summary();
    EXPECT_EQ(s.join_corners, 4u);  // u = 0 (0), u = 1 (2), u = 2 (2, never), u = 3 (3, never)
    EXPECT_EQ(s.join_never, 2u);
    EXPECT_EQ(s.join_delay_sum, 7u);
    EXPECT_EQ(s.join_delay_max, 3u);
    EXPECT_DOUBLE_EQ(s.join_delay_mean(), 7.0 / 4.0);
    // The waiting episode is only added when the summary is asked for: asking twice is the same.
    EXPECT_EQ(sc.summary().join_corners, 4u);
}

TEST(ScorerAngles, ATakeWithoutAnglesHasNoBands) {
    auto gt = row_truth({10, 20}, {true, true});
    for (auto& g : gt)
        g.angle_deg[0] = g.angle_deg[1] = std::numeric_limits<double>::quiet_NaN();
    Scorer sc;
    ASSERT_TRUE(sc.begin(model_frame({0, 1}, {S0, S0}), gt).ok());
    const ScoreSummary s = sc.summary();
    for (const auto& b : s.by_angle)
        EXPECT_EQ(b.visible, 0u);
    EXPECT_EQ(s.join_corners, 0u);
}

// ---- A closed sleeve: the truth's v wraps with period N ----

constexpr int kAround = 8;  // squares around the synthetic sleeve: truth v in [-4, 4)

// Rows u = 0..2 of a ring of kAround corners on a cylinder of radius 25 mm (axis along x).
cv::Point3d ring_point(int u, int v) {
    const double a = 2.0 * CV_PI * v / kAround;
    return {20.0 * u, 25.0 * std::cos(a), 1000.0 + 25.0 * std::sin(a)};
}

std::vector<GroundTruthCorner> ring_truth() {
    std::vector<GroundTruthCorner> gt;
    for (int u = 0; u < 3; ++u) {
        for (int v = -kAround / 2; v < kAround / 2; ++v) {
            GroundTruthCorner c;
            c.u = u;
            c.v = v;
            c.pos_mm = ring_point(u, v);
            c.vis_left = c.vis_right = true;
            gt.push_back(c);
        }
    }
    return gt;
}

// The model's lattice in its own frame: grid (x, y) = (truth v + 10, truth u), a transposition
// (transform 5) and an offset the scorer must find at frame 0. Each vertex is given by the truth
// (u, v) it was grown as (v unwrapped: beyond the truth's range) and the truth corner it sits on.
struct RingVertex {
    int u, v_grown;
    int v_at;
    double err_mm = 0;
};

MeshFrame ring_frame(const std::vector<RingVertex>& vs) {
    std::vector<cv::Point2i> grid;
    MeshFrame f;
    for (const RingVertex& r : vs) {
        grid.emplace_back(r.v_grown + 10, r.u);
        const cv::Point3d p = ring_point(r.u, r.v_at);
        f.pos_mm.emplace_back(float(p.x), float(p.y), float(p.z + r.err_mm));
        f.state.push_back(S0);
    }
    f.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(grid));
    return f;
}

MeshFrame ring_front() {  // frame 0: the front of the sleeve, v = -1..1, rows 0..2
    std::vector<RingVertex> vs;
    for (int u = 0; u < 3; ++u)
        for (int v = -1; v <= 1; ++v)
            vs.push_back({u, v, v});
    return ring_frame(vs);
}

TEST(ScorerWrap, AGridGrownPastTheSeamMapsOntoTheTruthModuloN) {
    const auto gt = ring_truth();
    Scorer sc(ScorerOptions{kAround});
    ASSERT_TRUE(sc.begin(ring_front(), gt).ok());
    EXPECT_EQ(sc.summary().grid_transform, 5);
    // The sleeve turned: row 1 grown on from v = 2 to v = 9, round the seam (truth 3 -> -4) and
    // back to the front (8 -> 0, 9 -> 1): every vertex on its own truth corner.
    std::vector<RingVertex> vs;
    for (int v = 2; v <= 9; ++v)
        vs.push_back({1, v, v >= kAround / 2 ? v - kAround : v});
    sc.add(ring_frame(vs), gt);
    const ScoreSummary s = sc.summary();
    EXPECT_EQ(s.identity_errors, 0u);
    EXPECT_EQ(s.unmapped_vertices, 0u);
    EXPECT_EQ(s.state[0].count, 9u + 8u);
    EXPECT_LT(s.state[0].max_mm, 1e-3);
    EXPECT_EQ(sc.to_truth({9 + 10, 1}), cv::Point2i(1, 1));
    EXPECT_EQ(sc.to_truth({4 + 10, 2}), cv::Point2i(2, -4));
    EXPECT_EQ(sc.to_truth({-5 + 10, 0}), cv::Point2i(0, 3));  // the other way round too

    // Without the period the same lattice leaves the truth at the seam.
    Scorer open;
    ASSERT_TRUE(open.begin(ring_front(), gt).ok());
    open.add(ring_frame(vs), gt);
    EXPECT_EQ(open.summary().unmapped_vertices, 6u);  // v = 4..9 have no truth corner
}

TEST(ScorerWrap, TwoVerticesOnOneTruthCornerAreOneIdentityErrorAFrame) {
    const auto gt = ring_truth();
    Scorer sc(ScorerOptions{kAround});
    ASSERT_TRUE(sc.begin(ring_front(), gt).ok());
    // Row 1 grown all the way round without closing: v = 0..8, 8 back on corner 0, which the
    // vertex grown as 0 still tracks (0.5 mm nearer).
    std::vector<RingVertex> vs;
    for (int v = 0; v <= 8; ++v)
        vs.push_back({1, v, v >= kAround / 2 ? v - kAround : v, v == 8 ? 1.0 : 0.5});
    const MeshFrame dup = ring_frame(vs);
    sc.add(dup, gt);
    EXPECT_EQ(sc.summary().identity_errors, 1u);
    EXPECT_EQ(sc.summary().identity_vertices, 1u);
    sc.add(dup, gt);
    EXPECT_EQ(sc.summary().identity_errors, 2u);  // once a frame
    EXPECT_EQ(sc.summary().identity_vertices, 1u);
    EXPECT_EQ(sc.summary().unmapped_vertices, 0u);
    // The old column interpolated behind the new one, far from the truth: still the duplicate
    // (the state-0 vertex keeps the corner), counted once; the state-0 one is no error.
    MeshFrame behind = ring_frame(vs);
    behind.state[0] = S2;  // the vertex grown as v = 0
    behind.pos_mm[0].z += 30.f;
    sc.add(behind, gt);
    EXPECT_EQ(sc.summary().identity_errors, 3u);
    EXPECT_EQ(sc.summary().identity_vertices, 2u);
    EXPECT_EQ(sc.summary().state[2].count, 1u);
}

TEST(ScorerWrap, DriftAcrossTheSeamIsAnIdentityError) {
    const auto gt = ring_truth();
    Scorer sc(ScorerOptions{kAround});
    ASSERT_TRUE(sc.begin(ring_front(), gt).ok());
    // Grown as v = 3, the last column before the seam, but sitting on -4, across it.
    sc.add(ring_frame({{1, 2, 2}, {1, 3, -4}}), gt);
    EXPECT_EQ(sc.summary().identity_errors, 1u);
}

}  // namespace
}  // namespace skincap::core
