// SPDX-License-Identifier: Apache-2.0
// Tracking and reconstruction on rendered scenes, scored against the simulator's ground truth.
#include "skincap/core/track/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "../temp_dir.hpp"
#include "skincap/core/base/calibration.hpp"
#include "skincap/core/io/rest_model_file.hpp"
#include "skincap/core/io/tracker_state_file.hpp"
#include "skincap/core/sim/scene.hpp"
#include "skincap/core/sim/scoring.hpp"
#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/xcorner.hpp"

namespace skincap::core {
namespace {

struct TrackRun {
    ScoreSummary score;
    size_t rest_vertices = 0, final_vertices = 0;
    double mu = 0, sigma = 0;
    cv::Point2i period{0, 0};  // of the last frame's topology
    size_t seam_quads = 0;     // its faces across the seam
};

TrackRun track_scenario(Scenario scenario, int frames, uint64_t seed = 3,
                        const TrackerParams& prm = {}) {
    SceneConfig cfg;
    cfg.scenario = scenario;
    cfg.seed = seed;
    auto scene = SuitScene::create(cfg);
    EXPECT_TRUE(scene.ok());
    cv::Mat left, right;
    scene->render(0, 0, 0, left);
    scene->render(1, 0, 0, right);
    auto rest = rest_model_from_images(left, right, scene->calibration(), scene->fabric().square_mm,
                                       {}, {});
    EXPECT_TRUE(rest.ok()) << (rest.ok() ? "" : rest.error().message);
    TrackRun run;
    if (!rest.ok())
        return run;
    const int around = scene->fabric().around_squares;  // the seam scenario's closed sleeve
    EXPECT_TRUE(close_around(*rest, around).ok());
    run.rest_vertices = rest->topology->vertex_count();
    run.mu = rest->mu_mm;
    run.sigma = rest->sigma_mm;
    auto tracker = Tracker::create(*rest, scene->calibration(), prm);
    EXPECT_TRUE(tracker.ok());
    Scorer scorer(ScorerOptions{around});
    MeshFrame mesh;
    for (int f = 0; f < frames; ++f) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        if (f > 0) {
            scene->render(0, t, uint64_t(f), left);
            scene->render(1, t, uint64_t(f), right);
        }
        EXPECT_TRUE((*tracker)->track(left, right, uint64_t(f), t, mesh).ok());
        const auto gt = scene->ground_truth(t);
        if (f == 0)
            EXPECT_TRUE(scorer.begin(mesh, gt).ok());
        else
            scorer.add(mesh, gt);
        // Every vertex known to the lattice is in every later frame.
        EXPECT_EQ(mesh.pos_mm.size(), mesh.topology->vertex_count());
    }
    run.score = scorer.summary();
    run.final_vertices = mesh.pos_mm.size();
    run.period = mesh.topology->period;
    for (const auto& q : mesh.topology->quads) {
        // A face across the seam: its corners' grid u (or v) differ by more than one square.
        for (int a = 0; a < 4; ++a) {
            const cv::Point2i d = mesh.topology->grid_uv[q[size_t(a)]] -
                                  mesh.topology->grid_uv[q[size_t((a + 1) % 4)]];
            if (std::abs(d.x) > 1 || std::abs(d.y) > 1) {
                ++run.seam_quads;
                break;
            }
        }
    }
    const auto& s0 = run.score.state[0];
    const auto& s1 = run.score.state[1];
    const auto& s2 = run.score.state[2];
    std::printf(
        "%-9s rest %zu vertices (mu %.3f sigma %.3f mm), %zu at the end: state-0 RMSE %.4f mm, max "
        "%.3f mm, coverage %.4f, identity errors %llu; state 1: %llu RMSE %.3f mm, state 2: %llu "
        "RMSE %.3f mm max %.2f, state 3: %llu; re-acquired %llu, mean delay %.2f frames, max "
        "%llu, longest absence %llu frames\n",
        scenario_name(scenario), run.rest_vertices, run.mu, run.sigma, run.final_vertices,
        s0.rmse_mm, s0.max_mm, run.score.coverage(), (unsigned long long)run.score.identity_errors,
        (unsigned long long)s1.count, s1.rmse_mm, (unsigned long long)s2.count, s2.rmse_mm,
        s2.max_mm, (unsigned long long)run.score.state[3].count,
        (unsigned long long)run.score.reacquired, run.score.reacq_delay_mean(),
        (unsigned long long)run.score.reacq_delay_max,
        (unsigned long long)run.score.reacq_longest_hidden);
    return run;
}

// Issue 16's targets: the whole visible suit reported, by viewing angle (the larger of the two
// views), new corners joining at once, with no identity error and state-0 precision by band.
// Where a target is not met, the test holds the code to what it measures (named at the call).
// The precision target beyond 60 deg is for 60-75 deg as one band (as accuracy.sh reads
// it); each of its two parts is held too, 70-75 deg (few state-0 corners, the least precise) a
// little looser.
struct SurfaceBounds {
    double share_60 = 0.995, worst_60 = 0.98;
    double share_60_70 = 0.90, share_70_75 = 0.50;
    double rmse_60_mm = 0.1, rmse_60_75_mm = 0.3, rmse_60_70_mm = 0.3, rmse_70_75_mm = 0.35;
};

// State-0 RMSE over 60-75 deg, both bands pooled (0 without a state-0 corner there).
double rmse_60_75_mm(const ScoreSummary& s) {
    const auto& b = s.by_angle;
    const uint64_t n = b[2].state0_scored + b[3].state0_scored;
    return n ? std::sqrt((b[2].state0_sum2_mm2 + b[3].state0_sum2_mm2) / double(n)) : 0;
}

void expect_whole_surface(const ScoreSummary& s, const std::string& name,
                          const SurfaceBounds& bound = {}) {
    const auto& b = s.by_angle;  // <=45, 45-60, 60-70, 70-75, <=60
    std::printf(
        "%s: <=60 %.4f (worst %.4f), 60-70 %.4f, 70-75 %.4f; join delay %.3f (max %llu, "
        "never %llu); RMSE <=60 %.4f, 60-70 %.4f, 70-75 %.4f, 60-75 %.4f mm\n",
        name.c_str(), b[4].mean_share(), b[4].worst, b[2].mean_share(), b[3].mean_share(),
        s.join_delay_mean(), (unsigned long long)s.join_delay_max, (unsigned long long)s.join_never,
        b[4].rmse_mm(), b[2].rmse_mm(), b[3].rmse_mm(), rmse_60_75_mm(s));
    EXPECT_GT(b[4].visible, 0u) << name;
    EXPECT_GE(b[4].mean_share(), bound.share_60) << name;
    EXPECT_GE(b[4].worst, bound.worst_60) << name;
    EXPECT_GE(b[2].mean_share(), bound.share_60_70) << name;
    EXPECT_GE(b[3].mean_share(), bound.share_70_75) << name;
    EXPECT_LE(s.join_delay_mean(), 1.0) << name;
    EXPECT_EQ(s.identity_errors, 0u) << name;
    EXPECT_LE(b[4].rmse_mm(), bound.rmse_60_mm) << name;
    EXPECT_LE(b[2].rmse_mm(), bound.rmse_60_70_mm) << name;
    EXPECT_LE(b[3].rmse_mm(), bound.rmse_70_75_mm) << name;
    EXPECT_LE(rmse_60_75_mm(s), bound.rmse_60_75_mm) << name;
}

// The accuracy table of scripts/accuracy.sh runs 240 frames; 90 keep the test short. Bounds
// are the where met, else just below what this code measures, so a regression fails.
TEST(Tracker, RestIsTrackedExactly) {
    const TrackRun r = track_scenario(Scenario::rest, 60);
    EXPECT_LE(r.score.state[0].rmse_mm, 0.3);
    EXPECT_LE(r.score.state[0].max_mm, 5.0);
    EXPECT_GE(r.score.coverage(), 0.98);
    EXPECT_EQ(r.score.identity_errors, 0u);
    EXPECT_NEAR(r.mu, 20.0, 0.2);  // the fabric's true square
    expect_whole_surface(r.score, "rest");
}

TEST(Tracker, BulgeFastAndFlexion) {
    for (Scenario s : {Scenario::bulge, Scenario::fast, Scenario::flexion}) {
        const TrackRun r = track_scenario(s, 90);
        EXPECT_LE(r.score.state[0].rmse_mm, 0.3) << scenario_name(s);
        EXPECT_LE(r.score.state[0].max_mm, 5.0) << scenario_name(s);
        EXPECT_GE(r.score.coverage(), 0.98) << scenario_name(s);
        EXPECT_EQ(r.score.identity_errors, 0u) << scenario_name(s);
        EXPECT_NEAR(r.mu, 20.0, 0.2) << scenario_name(s);
        expect_whole_surface(r.score, scenario_name(s));
    }
}

// The stress family (every scene parameter drawn from the seed: lens, light, blur, noise, square
// size, distance, a turning arm, flexion, an occluder): a seeded subset of
// scripts/accuracy.sh --stress, whose 24 seeds are run on demand.
TEST(Tracker, StressSeedsKeepTheWholeVisibleSurface) {
    const TrackRun r1 = track_scenario(Scenario::stress, 60, 1);
    expect_whole_surface(r1.score, "stress seed 1");
    // The grazing checks (TrackerParams::grazing_above_deg) are for corners found in that view in
    // the last frame. Searched so where a corner had been lost (hidden by the occluder, say), they
    // took points up to 0.96 mm off here (0.66 mm at most now; 2.9 mm before they stopped at 70
    // deg) and, before that bound, 8.9 mm off on seed 2's take through the CLI.
    EXPECT_LE(r1.score.state[0].max_mm, 0.8);
    // Seed 2: the arm 1.29 m away, noise 3.6 grey levels. State-0 precision without the grading
    // (TrackerParams::state0_max_error_mm): 0.114, 0.316 and 0.373 mm at <= 60, 60-70 and 70-75
    // deg; with it 0.105, 0.260 and none left in state 0 at 70-75 deg (all in state 1).
    SurfaceBounds far;
    far.rmse_60_mm = 0.11, far.rmse_60_70_mm = 0.28;
    const TrackRun r2 = track_scenario(Scenario::stress, 60, 2);
    expect_whole_surface(r2.score, "stress seed 2", far);
}

// A closed sleeve (14 squares around) turning 316 degrees: the lattice grows round it and meets the
// columns it started from across the seam, finds them again with their identity (no second vertex
// for one corner, which the scorer counts as an identity error), and the mesh closes: faces across
// the seam, never more vertices than the sleeve has corners. Before the lattice wrapped: 244
// vertices for 196 corners, 48 of them duplicates; before lattice neighbours not found were looked
// for as joining corners: 91.5 % at <= 60 deg, worst frame 46 %, joins waiting 2.7 frames (the
// columns coming back round had only their stale predictions).
TEST(Tracker, ClosedSleeveMeetsItselfAcrossTheSeam) {
    const TrackRun r = track_scenario(Scenario::seam, 120);
    EXPECT_EQ(r.period, cv::Point2i(14, 0));  // the rest lattice's u goes around (sim's v)
    EXPECT_GE(r.seam_quads, 10u);             // a ring of faces across the seam, most rows
    EXPECT_LE(r.final_vertices, 14u * 14u);
    EXPECT_GE(r.final_vertices, 14u * 12u);
    EXPECT_LE(r.score.state[0].rmse_mm, 0.1);
    // The back of the sleeve, hidden for seconds, is interpolated (8.6 mm RMSE: the paper's fill
    // drifts in so deep a hole); next to the columns found again it must not be thrown across the
    // arm by last positions of another time (one-view 16 mm and fills 96 mm RMSE before those
    // edges and offsets were left out).
    // 1.80 mm one-view RMSE here before rows found again together were validated by their edges
    // and lines (validate()'s second pass), 1.27 mm after.
    // 1.38 mm since corners turning away are followed (TrackerParams::grazing_above_deg; 93
    // estimates, 103 at 1.27 mm before: some of those are measured now).
    EXPECT_LE(r.score.state[1].rmse_mm, 1.6);
    EXPECT_LE(r.score.state[2].rmse_mm, 12.0);
    expect_whole_surface(r.score, "seam");
}

// Seed 21 bends the elbow until the fabric on its outer side is stretched by 30 % (27.5 mm edges
// on 20.3 mm squares), past the validity band: those rows must still join and stay. Before edges
// could stretch: 97.6 % at <= 60 deg, joins waiting up to 16 frames (its take through the CLI);
// 98.6 % and 16 frames here. Two corners of the row turning into view at the elbow join 4 and 5
// frames late, near 55 deg, so <= 60 deg, its worst frame and 60-70 deg miss the targets
// (measured 99.21 %, 89.7 % and 66.4 %; with the extension's lower threshold 99.47 %, 89.7 %
// and 75.2 %). Those corners now join earlier (at 66-67 deg through the CLI), where the fabric
// is most stretched: an edge from them fails, and it must not count against the corner beside
// them that is tracked where its own motion puts it (validate()'s anchored rule; without it the
// worst frame here is 86.2 %).
TEST(Tracker, StretchedFabricJoinsAndStays) {
    const TrackRun r = track_scenario(Scenario::stress, 60, 21);
    SurfaceBounds stretched;
    stretched.share_60 = 0.99, stretched.worst_60 = 0.89, stretched.share_60_70 = 0.65;
    expect_whole_surface(r.score, "stress seed 21", stretched);
    EXPECT_LE(r.score.join_delay_max, 6u);
}

// Seed 4's occluder cuts across the sleeve's last column: (15, 0) stays in view in both cameras
// while its neighbours are hidden in one or turned away, so no edge can check it, and it was
// estimated for a frame or two; found again close to its estimate, it is reported at once. Before
// (an isolated corner needed two measured frames of its own): 96.15 % in the worst frame at
// <= 60 deg (frame 69), with that corner interpolated for 4 frames while in plain view.
TEST(Tracker, IsolatedCornerFoundAgainAfterAShortGapIsReported) {
    // (60-70 and 70-75 deg met their targets here only once the extension took the grazing
    // checks: 0.9073 and 0.4731 before, 0.9572 and 0.5823 after, over these 75 frames.)
    const TrackRun r = track_scenario(Scenario::stress, 75, 4);
    expect_whole_surface(r.score, "stress seed 4");
}

// Seed 19, frame 53: corner (1, 0) at 56 deg is found in the left view only (the sleeve's own
// curve hides its two lower squares from the right camera), and of its neighbours only one is
// valid, so it has one edge. An edge alone leaves two depths; the bend of its grid line through
// that neighbour and the next pins one (Tracker: a pinned one-view estimate). Before, a one-view
// estimate needed two edges: 97.37 % at <= 60 deg in that frame, the corner interpolated.
TEST(Tracker, CornerHeldByOneEdgeAndItsLineIsReported) {
    const TrackRun r = track_scenario(Scenario::stress, 56, 19);
    expect_whole_surface(r.score, "stress seed 19");
}

// Seed 22 turns the sleeve's top row away from the cameras and from the lamp at once: at 67-70
// deg its squares beyond the corners are dark grey on black while those before them are lit, and
// the ring response of those X's is under the detector's 600. Searched with the extension's
// lower threshold (TrackerParams::extension_min_response), the row joins; with 600 it never
// did (through the CLI, 120 frames: 70.2 % at 60-70 deg before, 83.2 % with 300, 90.4 % with
// 150: with 300 the next row, its right view's responses 134-213, joined 12 frames late).
TEST(Tracker, RowTurningFromTheLightJoins) {
    // (With 600, measured when 300 was chosen: 60-70 deg 0.4589, 70-75 deg 0.3157 over these 30
    // frames; 300 is the run compared here.)
    const TrackRun r = track_scenario(Scenario::stress, 30, 22);
    TrackerParams half;
    half.extension_min_response = 300;
    const TrackRun at300 = track_scenario(Scenario::stress, 30, 22, half);
    const auto& b = r.score.by_angle;
    const auto& b3 = at300.score.by_angle;
    std::printf(
        "stress seed 22, 30 frames: 60-70 deg %.4f (with 300: %.4f), 70-75 deg %.4f (%.4f); "
        "state-0 RMSE 60-70 %.4f (%.4f), 70-75 %.4f (%.4f) mm\n",
        b[2].mean_share(), b3[2].mean_share(), b[3].mean_share(), b3[3].mean_share(),
        b[2].rmse_mm(), b3[2].rmse_mm(), b[3].rmse_mm(), b3[3].rmse_mm());
    // (30 frames with 150: 60-70 deg 0.7339 against 0.7292 with 300, 70-75 deg 0.8832 against
    // 0.8436.)
    EXPECT_GE(b[2].mean_share(), b3[2].mean_share());
    EXPECT_GE(b[3].mean_share(), b3[3].mean_share() + 0.025);
    EXPECT_EQ(at300.score.identity_errors, 0u);
    EXPECT_GE(b[2].mean_share(), 0.65);
    EXPECT_GE(b[3].mean_share(), 0.60);
    EXPECT_LE(b[2].rmse_mm(), 0.3);
    EXPECT_LE(b[3].rmse_mm(), 0.3);
    EXPECT_EQ(b[4].worst, 1.0);
    EXPECT_EQ(r.score.identity_errors, 0u);
}

// Seeds 7 and 11 turn rows away from the cameras until their squares beyond the corners curve
// out of sight: the X's boundaries bend and the lamp's light leaves them, and the small ring's
// checks lost those corners while they were still in plain view. Followed with looser checks
// (TrackerParams::grazing_above_deg), they stay. Through the CLI, 120 frames: seed 7 60-70 deg
// 83.0 -> 90.9 %, seed 11 70-75 deg 29.8 -> 40.8 % and its worst frame at <= 60 deg 92.3 -> 100 %.
TEST(Tracker, CornersTurningAwayAreFollowed) {
    TrackerParams off;
    off.grazing_above_deg = off.grazing_below_deg;
    for (uint64_t seed : {7u, 11u}) {
        const TrackRun r = track_scenario(Scenario::stress, 60, seed);
        const TrackRun before = track_scenario(Scenario::stress, 60, seed, off);
        const auto& b = r.score.by_angle;
        const auto& b0 = before.score.by_angle;
        std::printf(
            "stress seed %llu, 60 frames: 60-70 deg %.4f (not followed: %.4f), 70-75 deg %.4f "
            "(%.4f); state-0 RMSE 60-70 %.4f (%.4f), 70-75 %.4f (%.4f) mm\n",
            (unsigned long long)seed, b[2].mean_share(), b0[2].mean_share(), b[3].mean_share(),
            b0[3].mean_share(), b[2].rmse_mm(), b0[2].rmse_mm(), b[3].rmse_mm(), b0[3].rmse_mm());
        EXPECT_EQ(r.score.identity_errors, 0u) << seed;
        EXPECT_EQ(before.score.identity_errors, 0u) << seed;
        EXPECT_GE(b[2].mean_share(), b0[2].mean_share() + 0.02) << seed;
        EXPECT_GE(b[3].mean_share(), b0[3].mean_share() + 0.05) << seed;
        EXPECT_LE(b[4].rmse_mm(), 0.1) << seed;
    }
}

// Seed 18 turns rows back into view round the sleeve at 60-70 deg: dark where they turn from the
// lamp, their squares beyond the corners narrow, as a tracked corner turning away is. Searched by
// the extension with the strict checks they waited (here, 30 frames: 60-70 deg 0.8476, 70-75 deg
// 0.2994); with the grazing checks where the line the extension continues turns away
// (Tracker::Impl::turning_away), 0.9271 and 0.4806.
TEST(Tracker, RowComingBackAtAGrazingAngleJoins) {
    const TrackRun r = track_scenario(Scenario::stress, 30, 18);
    const auto& b = r.score.by_angle;
    std::printf(
        "stress seed 18, 30 frames: 60-70 deg %.4f, 70-75 deg %.4f; state-0 RMSE <= 60 deg "
        "%.4f, 60-70 %.4f mm; state 1 RMSE %.3f max %.3f mm\n",
        b[2].mean_share(), b[3].mean_share(), b[4].rmse_mm(), b[2].rmse_mm(),
        r.score.state[1].rmse_mm, r.score.state[1].max_mm);
    EXPECT_EQ(r.score.identity_errors, 0u);
    EXPECT_GE(b[2].mean_share(), 0.91);
    EXPECT_GE(b[3].mean_share(), 0.38);
    EXPECT_LE(b[4].rmse_mm(), 0.1);
    EXPECT_LE(b[2].rmse_mm(), 0.3);
}

// A patch of the sleeve estimated in one view with no measured corner among it (hidden from one
// camera by the occluder while the lattice around it is lost in the other) has only its edge
// lengths to fix its depth, and a patch tilted further along the rays fits them too. Such a group
// is kept only where it stays near its prediction. Without that here: state-1 RMSE 2.88 mm, max
// 10.7 mm (1.73 mm with it). Through the CLI (120 frames), seed 28 put a patch 41-52 mm behind
// the arm in frame 70 (state-1 RMSE 6.75 -> 1.00 mm, max 46.5 -> 8.26 mm), and with validate()'s
// near_px but not this check, corners found again there went up to 74.8 mm off into state 0.
TEST(Tracker, OneViewPatchWithoutAMeasuredCornerStaysNearItsPrediction) {
    const TrackRun r = track_scenario(Scenario::stress, 90, 7);
    const auto& s1 = r.score.state[1];
    std::printf("stress seed 7, 90 frames: state 1 %llu RMSE %.3f max %.3f mm\n",
                (unsigned long long)s1.count, s1.rmse_mm, s1.max_mm);
    EXPECT_EQ(r.score.identity_errors, 0u);
    EXPECT_LE(s1.max_mm, 4.0);
    EXPECT_LE(s1.rmse_mm, 1.0);
}

// Seed 25 turns a row into view beside a column whose line behind it is only two corners long
// (the rest estimated): continued straight it was predicted a third of a square off, outside the
// search window, and 7 of its corners joined 1-3 frames late at 56-59 deg (frames 70-73 through
// the CLI). Where a parallel line beside it already has the next corner, its step is used.
TEST(Tracker, RowBesideAShortLineJoinsAtOnce) {
    const TrackRun r = track_scenario(Scenario::stress, 75, 25);
    const auto& b = r.score.by_angle;
    std::printf(
        "stress seed 25, 75 frames: <=60 %.4f worst %.4f (frame %llu), join delay %.3f max "
        "%llu\n",
        b[4].mean_share(), b[4].worst, (unsigned long long)b[4].worst_frame,
        r.score.join_delay_mean(), (unsigned long long)r.score.join_delay_max);
    EXPECT_EQ(r.score.identity_errors, 0u);
    EXPECT_GE(b[4].worst, 0.98);
    EXPECT_LE(r.score.join_delay_max, 1u);
}

// A corner estimated in one view for a frame and found again in both, a few pixels from where the
// estimate projects, but with the estimate's depth off by more than validate()'s 3D tests allow
// (seed 17's corner (7, -1) in frame 55 through the CLI: 10.4 mm from its estimate, found 1 and
// 3.5 px from its projections on 32-35 px squares). Checked in the images (within 0.3 of a square
// in each), it is measured. Here without it: 96.30 % in the worst frame at <= 60 deg, 95.45 % at
// 45-60 deg.
TEST(Tracker, CornerFoundAgainNearItsOneViewEstimateIsMeasured) {
    const TrackRun r = track_scenario(Scenario::stress, 90, 15);
    const auto& b = r.score.by_angle;
    std::printf("stress seed 15, 90 frames: <=60 %.4f worst %.4f, 45-60 worst %.4f (frame %llu)\n",
                b[4].mean_share(), b[4].worst, b[1].worst, (unsigned long long)b[1].worst_frame);
    EXPECT_EQ(r.score.identity_errors, 0u);
    EXPECT_GE(b[4].worst, 0.98);
    EXPECT_GE(b[1].worst, 0.98);
}

// On a shaded, curved sleeve at 65-75 deg (stress seed 3: 18 mm squares at 1.28 m, light falling
// off, noise 3.7 grey levels), predictions at the corners' true projections and the squares from
// their neighbours': the rings as the tracker picks them (radius 3 under 10 px) find few at 70-75
// deg, the affine search most. Measured over six frames, both views: 70-75 deg, 78 corner-views,
// rings 1.3 %, affine 61.5 %; 65-70 deg, 34, rings 38.2 %, affine 70.6 %; 2D RMSE 0.223 px.
TEST(Tracker, AffineSearchFindsGrazingCornersAtTheirTrueProjections) {
    SceneConfig cfg;
    cfg.scenario = Scenario::stress;
    cfg.seed = 3;
    auto scene = SuitScene::create(cfg);
    ASSERT_TRUE(scene.ok());
    const XCornerParams p5, p3 = xcorner_params_for_ring_radius(3);
    int n[2] = {0, 0}, plain[2] = {0, 0}, affine[2] = {0, 0};  // 65-70, 70-75 deg
    double sum2 = 0;
    cv::Mat img;
    for (int f = 0; f < 120; f += 20) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        const auto gt = scene->ground_truth(t);
        std::map<std::pair<int, int>, size_t> at;
        std::vector<cv::Point3d> X;
        for (size_t i = 0; i < gt.size(); ++i)
            at[{gt[i].u, gt[i].v}] = i, X.push_back(gt[i].pos_mm);
        for (int v = 0; v < 2; ++v) {
            scene->render(v, t, uint64_t(f), img);
            std::vector<cv::Point2d> P;
            project_points(scene->calibration(), v, X, P);
            for (size_t i = 0; i < gt.size(); ++i) {
                const auto& g = gt[i];
                const double a = std::max(g.angle_deg[0], g.angle_deg[1]);
                if (!(g.seen[0] && g.seen[1] && a > 65 && a <= 75))
                    continue;
                auto nb = [&](int du, int dv) {
                    const auto it = at.find({g.u + du, g.v + dv});
                    return it == at.end() ? -1 : int(it->second);
                };
                const int u0 = nb(-1, 0), u1 = nb(1, 0), v0 = nb(0, -1), v1 = nb(0, 1);
                if (u0 < 0 || u1 < 0 || v0 < 0 || v1 < 0)
                    continue;
                const cv::Point2f su((P[size_t(u1)] - P[size_t(u0)]) * 0.5);
                const cv::Point2f sv((P[size_t(v1)] - P[size_t(v0)]) * 0.5);
                const double cr = std::fabs(double(su.x) * sv.y - double(su.y) * sv.x);
                const double narrow = cr / std::max(cv::norm(su), cv::norm(sv));
                const cv::Point2f q(P[i]);
                std::vector<XCornerFix> fp, fa;
                ASSERT_TRUE(refine_xcorners(img, {q}, 2, fp, narrow < 10 ? p3 : p5).ok());
                ASSERT_TRUE(refine_xcorners_affine(img, {{q, su, sv}}, 28, 6, fa).ok());
                const int b = a > 70 ? 1 : 0;
                ++n[b];
                plain[b] +=
                    fp[0].found && cv::norm(cv::Point2d(fp[0].corner.position_px) - P[i]) < 1;
                if (fa[0].found) {
                    const double e = cv::norm(cv::Point2d(fa[0].corner.position_px) - P[i]);
                    affine[b] += e < 1;
                    if (e < 1)
                        sum2 += e * e;
                }
            }
        }
    }
    const double rmse = std::sqrt(sum2 / std::max(1, affine[0] + affine[1]));
    std::printf(
        "65-70 deg: %d, rings %.3f, affine %.3f; 70-75 deg: %d, rings %.3f, affine %.3f; "
        "affine 2D RMSE %.3f px\n",
        n[0], double(plain[0]) / n[0], double(affine[0]) / n[0], n[1], double(plain[1]) / n[1],
        double(affine[1]) / n[1], rmse);
    ASSERT_GE(n[1], 50);
    EXPECT_GE(double(affine[1]) / n[1], 0.5);
    EXPECT_GE(affine[1] - plain[1], n[1] / 3);
    EXPECT_GE(affine[0], plain[0]);
    EXPECT_LE(rmse, 0.5);
}

// Corners at 70-75 deg, whose squares the image squeezes to 4-9 px one way: the search adapted to
// the local foreshortening (TrackerParams::affine_search, off by default) finds those the rings
// miss. Stress seed 7 (15.9 mm squares at 1.07 m), 45 frames: 33.2 % reported at 70-75 deg
// without it, 60.5 % with it; state-0 RMSE there 0.297 and 0.309 mm.
TEST(Tracker, SqueezedCornersAreFoundByTheAffineSearch) {
    TrackerParams on;
    on.affine_search = true;
    const TrackRun r0 = track_scenario(Scenario::stress, 45, 7);
    const TrackRun r1 = track_scenario(Scenario::stress, 45, 7, on);
    const auto &b0 = r0.score.by_angle, &b1 = r1.score.by_angle;
    std::printf(
        "stress seed 7, 45 frames: 70-75 %.4f -> %.4f, 60-70 %.4f -> %.4f, state-0 RMSE "
        "70-75 %.4f -> %.4f mm\n",
        b0[3].mean_share(), b1[3].mean_share(), b0[2].mean_share(), b1[2].mean_share(),
        b0[3].rmse_mm(), b1[3].rmse_mm());
    EXPECT_EQ(r1.score.identity_errors, 0u);
    EXPECT_GE(b1[3].mean_share(), 0.5);
    EXPECT_GE(b1[3].mean_share(), b0[3].mean_share() + 0.15);
    EXPECT_GE(b1[2].mean_share(), b0[2].mean_share());
    EXPECT_LE(b1[3].rmse_mm(), 0.4);
    EXPECT_GE(b1[4].worst, b0[4].worst);
}

// Precision (TrackerParams::state0_max_error_mm): on stress seed 3 (noise 3.7 grey levels, the
// arm 1.28 m away) corners triangulated at 60-75 deg are 0.3-0.4 mm off and the noisy take's
// face-on ones 0.09 mm. With the grading they go out in state 1, at the same positions: what is
// reported is the same corner for corner (the same share in every band), and what stays in state
// 0 is within its targets. Grading off, the same take misses them.
TEST(Tracker, ImpreciseCornersGoOutInStateOne) {
    TrackerParams off;
    off.state0_max_error_mm = 0;
    const TrackRun r0 = track_scenario(Scenario::stress, 30, 3, off);
    const TrackRun r1 = track_scenario(Scenario::stress, 30, 3);
    const auto &b0 = r0.score.by_angle, &b1 = r1.score.by_angle;
    // 60-75 deg: bins 2 and 3 pooled.
    const auto rmse_60_75 = [](const std::array<AngleBin, ScoreSummary::kAngleBins>& b) {
        const uint64_t n = b[2].state0_scored + b[3].state0_scored;
        return n ? std::sqrt((b[2].state0_sum2_mm2 + b[3].state0_sum2_mm2) / double(n)) : 0.0;
    };
    std::printf(
        "stress seed 3, 30 frames, state 0 without / with the grading: <=60 deg share %.4f / "
        "%.4f, RMSE %.4f / %.4f mm; 60-75 deg share %.4f / %.4f, RMSE %.4f / %.4f mm; state 1 "
        "%llu / %llu vertex-frames\n",
        b0[4].state0_share(), b1[4].state0_share(), b0[4].rmse_mm(), b1[4].rmse_mm(),
        double(b0[2].state0 + b0[3].state0) / double(b0[2].visible + b0[3].visible),
        double(b1[2].state0 + b1[3].state0) / double(b1[2].visible + b1[3].visible), rmse_60_75(b0),
        rmse_60_75(b1), (unsigned long long)r0.score.state[1].count,
        (unsigned long long)r1.score.state[1].count);
    for (int b = 0; b < ScoreSummary::kAngleBins; ++b) {
        EXPECT_EQ(b1[size_t(b)].reported, b0[size_t(b)].reported) << "band " << b;
        EXPECT_EQ(b1[size_t(b)].visible, b0[size_t(b)].visible) << "band " << b;
    }
    EXPECT_EQ(r1.score.identity_errors, 0u);
    // 60-75 deg: 0.32 mm off in state 0 without the grading; with it, all in state 1 here.
    const auto share0_60_75 = [](const std::array<AngleBin, ScoreSummary::kAngleBins>& b) {
        return double(b[2].state0 + b[3].state0) / double(b[2].visible + b[3].visible);
    };
    EXPECT_GT(rmse_60_75(b0), 0.3);
    EXPECT_GT(share0_60_75(b0), 0.5);
    EXPECT_LT(share0_60_75(b1), 0.05);
    // <= 60 deg: 0.148 -> 0.114 mm, short of the target (0.1 mm): this take's face-on corners
    // themselves are 0.09 mm off.
    EXPECT_GT(b0[4].rmse_mm(), 0.14);
    EXPECT_LE(b1[4].rmse_mm(), 0.12);
    // Demoted, not dropped: most of the face-on corners stay in state 0.
    EXPECT_GE(b1[0].state0_share(), 0.9);
    EXPECT_GT(r1.score.state[1].count, r0.score.state[1].count);
}

// The frame after the rest pose has no velocity yet: seed 13's arm moves about 4 px then, beyond
// the smallest search window, and lost 19 % of its corners in frame 1 before the first window
// after the rest pose was made the widest.
TEST(Tracker, FirstFrameAfterRestKeepsEveryCorner) {
    const TrackRun r = track_scenario(Scenario::stress, 8, 13);
    const auto& b = r.score.by_angle;
    EXPECT_GE(b[4].worst, 0.98);
    EXPECT_GE(b[4].mean_share(), 0.995);
    EXPECT_EQ(r.score.identity_errors, 0u);
}

// Core II's targets on the occlusion scenario: the fist passes in front of the arm (t = 0.5 to
// 2.5 s), hiding patches in one view and in both.
TEST(Tracker, OcclusionsKeepIdentitiesAndComeBack) {
    const TrackRun r = track_scenario(Scenario::occlusion, 180);
    EXPECT_LE(r.score.state[0].rmse_mm, 0.3);
    EXPECT_LE(r.score.state[0].max_mm, 5.0);
    EXPECT_GE(r.score.coverage(), 0.98);
    EXPECT_EQ(r.score.identity_errors, 0u);
    EXPECT_GT(r.score.state[1].count, 0u);
    EXPECT_LE(r.score.state[1].rmse_mm, 1.5);
    EXPECT_GT(r.score.state[2].count, 0u);
    EXPECT_LE(r.score.state[2].rmse_mm, 2.5);
    EXPECT_GT(r.score.reacquired, 0u);
    EXPECT_LE(r.score.reacq_delay_mean(), 2.0);
    // The worst frame misses 98 % (measured 97.4 %): corners on the fist's outline, the corner
    // itself in view but half its X-junction behind the fist.
    SurfaceBounds outline;
    outline.worst_60 = 0.97;
    expect_whole_surface(r.score, "occlusion", outline);
}

// A long occlusion: a card held in front of both cameras hides a patch of the bending arm for 40
// frames (the image masked, the ground truth's visibility masked alike); the patch must come back
// with the right identities, soon after it is visible again.
TEST(Tracker, LongOcclusionComesBackWithItsIdentities) {
    SceneConfig cfg;
    cfg.scenario = Scenario::flexion;
    cfg.seed = 3;
    auto scene = SuitScene::create(cfg);
    ASSERT_TRUE(scene.ok());
    const StereoCalibration& calib = scene->calibration();
    cv::Mat img[2];
    scene->render(0, 0, 0, img[0]);
    scene->render(1, 0, 0, img[1]);
    auto rest = rest_model_from_images(img[0], img[1], calib, 20, {}, {});
    ASSERT_TRUE(rest.ok());
    // The card: in each view, the box around the 3x3 corners nearest the lattice's middle.
    const auto gt0 = scene->ground_truth(0);
    cv::Point3d mid(0, 0, 0);
    for (const auto& p : rest->rest_pos_mm)
        mid += cv::Point3d(p);
    mid *= 1.0 / double(rest->rest_pos_mm.size());
    std::vector<cv::Point3d> near;
    for (const auto& p : rest->rest_pos_mm)
        near.push_back(cv::Point3d(p));
    std::sort(near.begin(), near.end(), [&](const cv::Point3d& a, const cv::Point3d& b) {
        return cv::norm(a - mid) < cv::norm(b - mid);
    });
    near.resize(9);
    cv::Rect card[2];
    for (int v = 0; v < 2; ++v) {
        std::vector<cv::Point2d> px;
        project_points(calib, v, near, px);
        std::vector<cv::Point2f> pf(px.begin(), px.end());
        card[v] = cv::boundingRect(pf);
        card[v] = cv::Rect(card[v].x - 12, card[v].y - 12, card[v].width + 24, card[v].height + 24);
    }
    constexpr int kFrom = 20, kTo = 60, kFrames = 100;  // hidden in frames [kFrom, kTo)
    auto tracker = Tracker::create(*rest, calib, {});
    ASSERT_TRUE(tracker.ok());
    Scorer scorer;
    MeshFrame mesh;
    uint64_t hidden_vertex_frames = 0;
    for (int f = 0; f < kFrames; ++f) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        const bool masked = f >= kFrom && f < kTo;
        for (int v = 0; v < 2; ++v) {
            if (f > 0)
                scene->render(v, t, uint64_t(f), img[v]);
            if (masked)
                img[v](card[v] & cv::Rect(0, 0, img[v].cols, img[v].rows)).setTo(cv::Scalar(128));
        }
        ASSERT_TRUE((*tracker)->track(img[0], img[1], uint64_t(f), t, mesh).ok());
        auto gt = scene->ground_truth(t);
        if (masked) {
            std::vector<cv::Point3d> pos;
            for (const auto& g : gt)
                pos.push_back(g.pos_mm);
            for (int v = 0; v < 2; ++v) {
                std::vector<cv::Point2d> px;
                project_points(calib, v, pos, px);
                // Hidden if the card covers the corner or the 8 px around it a detector needs.
                const cv::Rect grown(card[v].x - 8, card[v].y - 8, card[v].width + 16,
                                     card[v].height + 16);
                for (size_t i = 0; i < gt.size(); ++i) {
                    if (grown.contains(cv::Point(int(px[i].x), int(px[i].y))))
                        (v == 0 ? gt[i].vis_left : gt[i].vis_right) = false;
                }
            }
        }
        if (f == 0) {
            ASSERT_TRUE(scorer.begin(mesh, gt).ok());
        } else {
            scorer.add(mesh, gt);
        }
        if (masked)
            hidden_vertex_frames += mesh.report.state_counts[2] + mesh.report.state_counts[3];
    }
    const ScoreSummary& s = scorer.summary();
    std::printf(
        "long occlusion: %llu vertex-frames hidden, state-2 RMSE %.3f mm (max %.2f); re-acquired "
        "%llu, mean delay %.2f frames, max %llu, longest absence %llu frames; identity errors "
        "%llu; coverage %.4f\n",
        (unsigned long long)hidden_vertex_frames, s.state[2].rmse_mm, s.state[2].max_mm,
        (unsigned long long)s.reacquired, s.reacq_delay_mean(),
        (unsigned long long)s.reacq_delay_max, (unsigned long long)s.reacq_longest_hidden,
        (unsigned long long)s.identity_errors, s.coverage());
    EXPECT_GE(s.reacq_longest_hidden, 30u);
    EXPECT_GE(s.reacquired, 9u);
    EXPECT_LE(s.reacq_delay_mean(), 2.0);
    EXPECT_EQ(s.identity_errors, 0u);
    EXPECT_EQ(s.reacq_pending, 0u);
}

// A restart resumes from the saved snapshot: the corners that joined the lattice after the rest
// pose keep their grid coordinates (identities) and tracking goes on from the last positions.
TEST(Tracker, ResumesFromASnapshotWithTheCornersThatJoined) {
    SceneConfig cfg;
    cfg.scenario = Scenario::flexion;
    cfg.seed = 3;
    auto scene = SuitScene::create(cfg);
    ASSERT_TRUE(scene.ok());
    const StereoCalibration& calib = scene->calibration();
    // The rest pose with the 12 corners farthest right in the left view covered in both views:
    // they are not in the rest model, and join the lattice once uncovered.
    auto gt0 = scene->ground_truth(0);
    std::vector<cv::Point3d> pos0;
    for (const auto& g : gt0)
        pos0.push_back(g.pos_mm);
    std::vector<cv::Point2d> left_px;
    project_points(calib, 0, pos0, left_px);
    std::vector<size_t> order(pos0.size());
    for (size_t i = 0; i < order.size(); ++i)
        order[i] = i;
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return left_px[a].x > left_px[b].x; });
    std::vector<cv::Point3d> covered;
    for (size_t k = 0; k < 12 && k < order.size(); ++k)
        covered.push_back(pos0[order[k]]);
    cv::Mat img[2];
    for (int v = 0; v < 2; ++v) {
        scene->render(v, 0, 0, img[v]);
        std::vector<cv::Point2d> px;
        project_points(calib, v, covered, px);
        std::vector<cv::Point2f> pf(px.begin(), px.end());
        cv::Rect r = cv::boundingRect(pf);
        r = cv::Rect(r.x - 14, r.y - 14, r.width + 28, r.height + 28);
        img[v](r & cv::Rect(0, 0, img[v].cols, img[v].rows)).setTo(cv::Scalar(128));
    }
    auto rest = rest_model_from_images(img[0], img[1], calib, 20, {}, {});
    ASSERT_TRUE(rest.ok()) << rest.error().message;
    const size_t rest_n = rest->topology->vertex_count();

    auto a = Tracker::create(*rest, calib, {});
    ASSERT_TRUE(a.ok());
    MeshFrame mesh;
    constexpr int kCut = 30, kFrames = 60;
    ASSERT_TRUE((*a)->track(img[0], img[1], 0, 0, mesh).ok());
    for (int f = 1; f <= kCut; ++f) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        for (int v = 0; v < 2; ++v)
            scene->render(v, t, uint64_t(f), img[v]);
        ASSERT_TRUE((*a)->track(img[0], img[1], uint64_t(f), t, mesh).ok());
    }
    const size_t joined_n = mesh.pos_mm.size();
    std::printf("snapshot: rest %zu vertices, %zu after %d frames\n", rest_n, joined_n, kCut);
    ASSERT_GT(joined_n, rest_n) << "no corner joined the lattice: the test shows nothing";

    test::TempDir dir("skincap_snapshot");
    const auto file = dir.path() / "tracker_state.yml";
    ASSERT_TRUE(save_tracker_snapshot(file, (*a)->snapshot()).ok());
    EXPECT_FALSE(std::filesystem::exists(file.string() + ".tmp"));
    auto snap = load_tracker_snapshot(file);
    ASSERT_TRUE(snap.ok()) << snap.error().message;
    EXPECT_EQ(snap->frames, uint64_t(kCut + 1));
    EXPECT_EQ(snap->vertex_count(), joined_n);

    auto b = Tracker::create(*rest, calib, {});  // resumed from the snapshot
    auto c = Tracker::create(*rest, calib, {});  // resumed from the rest model only
    ASSERT_TRUE(b.ok() && c.ok());
    ASSERT_TRUE((*b)->restore(*snap).ok());
    EXPECT_FALSE((*b)->restore(*snap).ok());  // only into a fresh tracker
    Scorer scorer;
    MeshFrame mb, mc;
    size_t c_first_n = 0;
    for (int f = kCut + 1; f <= kFrames; ++f) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        for (int v = 0; v < 2; ++v)
            scene->render(v, t, uint64_t(f), img[v]);
        ASSERT_TRUE((*b)->track(img[0], img[1], uint64_t(f), t, mb).ok());
        ASSERT_TRUE((*c)->track(img[0], img[1], uint64_t(f), t, mc).ok());
        if (f == kCut + 1) {
            // The first frame after the restart already has every corner that had joined.
            EXPECT_EQ(mb.pos_mm.size(), joined_n);
            c_first_n = mc.pos_mm.size();
            ASSERT_TRUE(scorer.begin(mb, scene->ground_truth(t)).ok());
        } else {
            scorer.add(mb, scene->ground_truth(t));
        }
    }
    const ScoreSummary& s = scorer.summary();
    std::printf(
        "resumed: %llu frames, state-0 RMSE %.4f mm, coverage %.4f, identity errors %llu; "
        "a tracker resumed from the rest model alone starts with %zu vertices\n",
        (unsigned long long)s.frames, s.state[0].rmse_mm, s.coverage(),
        (unsigned long long)s.identity_errors, c_first_n);
    EXPECT_EQ(s.identity_errors, 0u);
    EXPECT_LE(s.state[0].rmse_mm, 0.3);
    EXPECT_GE(s.coverage(), 0.95);
    EXPECT_LT(c_first_n, joined_n);

    // Refusals: another rest model's snapshot, inconsistent arrays, a damaged file.
    auto other = *snap;
    other.grid_uv[0].x += 1000;
    auto d = Tracker::create(*rest, calib, {});
    EXPECT_FALSE((*d)->restore(other).ok());
    other = *snap;
    other.state.pop_back();
    EXPECT_FALSE((*d)->restore(other).ok());
    {
        std::ofstream out(file);
        out << "%YAML:1.0\nskincap_tracker_state_version: 1\nframes: 3\n";
    }
    auto bad = load_tracker_snapshot(file);
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.error().message.find("grid_uv"), std::string::npos) << bad.error().message;
    EXPECT_NE(bad.error().message.find(file.string()), std::string::npos);
}

// The rest pose of the default scene and its rest model.
class TrackerAtRest : public ::testing::Test {
  protected:
    void SetUp() override {
        auto scene = SuitScene::create(SceneConfig{});
        ASSERT_TRUE(scene.ok());
        calib_ = scene->calibration();
        scene->render(0, 0, 0, left_);
        scene->render(1, 0, 0, right_);
        auto rest = rest_model_from_images(left_, right_, calib_, 20, {}, {});
        ASSERT_TRUE(rest.ok());
        rest_ = std::move(*rest);
    }
    StereoCalibration calib_;
    cv::Mat left_, right_;
    RestModel rest_;
};

TEST_F(TrackerAtRest, ResumesFromASavedRestModel) {
    const auto file = std::filesystem::temp_directory_path() / "skincap-tracker-rest.yml";
    ASSERT_TRUE(save_rest_model(file, rest_).ok());
    auto loaded = load_rest_model(file);
    std::filesystem::remove(file);
    ASSERT_TRUE(loaded.ok());
    auto a = Tracker::create(rest_, calib_, {});
    auto b = Tracker::create(*loaded, calib_, {});
    MeshFrame fa, fb;
    ASSERT_TRUE((*a)->track(left_, right_, 0, 0, fa).ok());
    ASSERT_TRUE((*b)->track(left_, right_, 0, 0, fb).ok());
    EXPECT_EQ(fa.pos_mm, fb.pos_mm);
    EXPECT_EQ(fa.state, fb.state);
}

TEST_F(TrackerAtRest, RejectsBadInput) {
    auto t = Tracker::create(rest_, calib_, {});
    MeshFrame f;
    const cv::Mat small(100, 100, CV_8UC1, cv::Scalar(128));
    auto s = (*t)->track(small, right_, 5, 0, f);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.error().message.find("frame 5"), std::string::npos);
    // A blank rest pose has no fabric.
    const cv::Mat blank(left_.size(), CV_8UC1, cv::Scalar(128));
    auto none = rest_model_from_images(blank, blank, calib_, 20, {}, {});
    ASSERT_FALSE(none.ok());
    EXPECT_NE(none.error().message.find("no fabric"), std::string::npos) << none.error().message;
}

}  // namespace
}  // namespace skincap::core

namespace skincap::core {
namespace {

// Gross errors injected into the fixes before triangulation, on a bulging arm: false matches (one
// view's fix moved onto the diagonal neighbour, a corner of the same kind) and trackers latched
// onto an occluder's edge (one view's fix moved 4 to 12 px). Flagged: not reported in state 0 in
// that frame, or reported within 1 mm of the truth (the error did not reach the mesh).
TEST(Tracker, ValidityCriterionFlagsGrossErrors) {
    SceneConfig cfg;
    cfg.scenario = Scenario::bulge;
    cfg.seed = 3;
    auto scene = SuitScene::create(cfg);
    ASSERT_TRUE(scene.ok());
    cv::Mat left, right;
    scene->render(0, 0, 0, left);
    scene->render(1, 0, 0, right);
    auto rest = rest_model_from_images(left, right, scene->calibration(), 20, {}, {});
    ASSERT_TRUE(rest.ok());
    // The lattice the tracker tracks in a frame (it grows as corners join, from frame 0 on).
    std::shared_ptr<const MeshTopology> topo = rest->topology;
    std::mt19937_64 rng(17);
    struct Injected {
        uint64_t frame;
        size_t vertex;
    };
    std::vector<Injected> injected;
    TrackerParams prm;
    prm.fault_injection = [&](uint64_t frame, int view, std::vector<XCornerFix>& fixes) {
        if (frame < 2 || view != int(frame % 2))
            return;
        for (int k = 0; k < 4; ++k) {
            const size_t i = std::uniform_int_distribution<size_t>(0, fixes.size() - 1)(rng);
            if (!fixes[i].found)
                continue;
            if (k % 2 == 0) {
                const int32_t a = topo->neighbours[i][0];
                const int32_t d = a >= 0 ? topo->neighbours[size_t(a)][1] : -1;
                if (d < 0 || !fixes[size_t(d)].found)
                    continue;
                fixes[i].corner.position_px = fixes[size_t(d)].corner.position_px;
            } else {
                const double r = std::uniform_real_distribution<double>(4, 12)(rng);
                const double t = std::uniform_real_distribution<double>(0, 6.2832)(rng);
                fixes[i].corner.position_px +=
                    cv::Point2f(float(r * std::cos(t)), float(r * std::sin(t)));
            }
            injected.push_back({frame, i});
        }
    };
    auto tracker = Tracker::create(*rest, scene->calibration(), prm);
    ASSERT_TRUE(tracker.ok());
    Scorer scorer;
    MeshFrame mesh;
    size_t flagged = 0, total = 0;
    for (int f = 0; f < 60; ++f) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        if (f > 0) {
            scene->render(0, t, uint64_t(f), left);
            scene->render(1, t, uint64_t(f), right);
        }
        const size_t before = injected.size();
        ASSERT_TRUE((*tracker)->track(left, right, uint64_t(f), t, mesh).ok());
        topo = (*tracker)->topology();
        const auto gt = scene->ground_truth(t);
        if (f == 0) {
            ASSERT_TRUE(scorer.begin(mesh, gt).ok());
            continue;
        }
        std::map<std::pair<int, int>, cv::Point3d> truth;
        for (const auto& g : gt)
            truth[{g.u, g.v}] = g.pos_mm;
        for (size_t q = before; q < injected.size(); ++q) {
            const size_t i = injected[q].vertex;
            const cv::Point2i tuv = scorer.to_truth(mesh.topology->grid_uv[i]);
            auto it = truth.find({tuv.x, tuv.y});
            if (it == truth.end())
                continue;
            ++total;
            flagged += mesh.state[i] != VertexState::triangulated ||
                       cv::norm(cv::Point3d(mesh.pos_mm[i]) - it->second) < 1.0;
        }
    }
    std::printf("gross errors injected %zu, flagged %zu (%.2f %%)\n", total, flagged,
                total ? 100.0 * double(flagged) / double(total) : 0.0);
    ASSERT_GE(total, 100u);
    EXPECT_GE(double(flagged), 0.99 * double(total));
}

}  // namespace
}  // namespace skincap::core
