// SPDX-License-Identifier: Apache-2.0
// The simulated scene: ground truth agrees with the image to a tenth of a pixel, visibility follows
// the occluder, the bulge stretches the suit, rendering is deterministic, bad configs are refused.
//
// With SKINCAP_WRITE_DOCS_IMAGES=<dir> the docs pictures are written there (rendered_pair.png,
// rendered_occlusion.png).
#include "skincap/core/sim/scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace skincap::core {
namespace {

constexpr int64_t kFrameNs = 16'666'667;  // 60 fps
constexpr int64_t kSecondNs = 1'000'000'000;

// Scenes are immutable and cheap to copy; creating one renders its backgrounds, so share them.
const SuitScene& scene(Scenario scenario, bool photometric) {
    static std::map<std::pair<Scenario, bool>, std::unique_ptr<SuitScene>> cache;
    auto& slot = cache[{scenario, photometric}];
    if (!slot) {
        SceneConfig config;
        config.scenario = scenario;
        config.photometric_effects = photometric;
        auto created = SuitScene::create(config);
        EXPECT_TRUE(created.ok()) << created.error().message;
        slot = std::make_unique<SuitScene>(std::move(*created));
    }
    return *slot;
}

std::vector<cv::Point2d> project(const StereoCalibration& calib, int view,
                                 const std::vector<cv::Point3d>& pts_mm) {
    std::vector<cv::Point2d> px;
    cv::Vec3d rvec;
    cv::Rodrigues(calib.rotation(view), rvec);
    cv::projectPoints(pts_mm, rvec, calib.translation_mm(view), calib.intrinsics(view),
                      calib.distortion(view), px);
    return px;
}

bool visible(const GroundTruthCorner& c, int view) {
    return view == 0 ? c.vis_left : c.vis_right;
}

using CornerMap = std::map<std::pair<int, int>, cv::Point3d>;

CornerMap by_grid(const std::vector<GroundTruthCorner>& gt) {
    CornerMap m;
    for (const auto& c : gt)
        m[{c.u, c.v}] = c.pos_mm;
    return m;
}

// Cosine between the suit's normal at a corner (from its grid neighbours) and the direction to the
// camera.
double facing_cos(const CornerMap& grid, const GroundTruthCorner& c, const cv::Vec3d& eye) {
    const auto at = [&](int u, int v) {
        const auto it = grid.find({u, v});
        return cv::Vec3d(it == grid.end() ? c.pos_mm : it->second);
    };
    const cv::Vec3d along_v = at(c.u, c.v + 1) - at(c.u, c.v - 1);
    const cv::Vec3d along_u = at(c.u + 1, c.v) - at(c.u - 1, c.v);
    const cv::Vec3d n = cv::normalize(along_v.cross(along_u));
    return n.dot(cv::normalize(eye - cv::Vec3d(c.pos_mm)));
}

struct Agreement {
    int count = 0;
    double mean_px = 0, max_px = 0;
};

// cornerSubPix on the rendered image, started 0.57 px off the projected ground truth, against the
// projection. `min_facing`: only corners facing the camera at least this much.
Agreement projection_agreement(const SuitScene& s, int view, int64_t t_ns, double min_facing) {
    const auto gt = s.ground_truth(t_ns);
    const CornerMap grid = by_grid(gt);
    const StereoCalibration& calib = s.calibration();
    const cv::Vec3d eye = -(calib.rotation(view).t() * calib.translation_mm(view));
    std::vector<cv::Point3d> pts;
    for (const auto& c : gt) {
        if (visible(c, view) && facing_cos(grid, c, eye) >= min_facing)
            pts.push_back(c.pos_mm);
    }
    Agreement a;
    if (pts.empty())
        return a;
    const std::vector<cv::Point2d> px = project(calib, view, pts);
    std::vector<cv::Point2f> refined;
    for (const auto& p : px)
        refined.emplace_back(static_cast<float>(p.x + 0.45), static_cast<float>(p.y - 0.35));
    cv::Mat img;
    s.render(view, t_ns, 0, img);
    cv::cornerSubPix(img, refined, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
    double sum = 0;
    for (size_t i = 0; i < px.size(); ++i) {
        const double e = std::hypot(refined[i].x - px[i].x, refined[i].y - px[i].y);
        sum += e;
        a.max_px = std::max(a.max_px, e);
    }
    a.count = static_cast<int>(px.size());
    a.mean_px = sum / a.count;
    return a;
}

// The required figure. Corners well facing the camera (cos >= 0.7, within ~45 degrees of the line
// of sight): further round the arm the Lambert shading changes by tens of percent across
// cornerSubPix's 11x11 window and biases it by more than 0.1 px, and near the silhouette the window
// leaves the suit. Those corners are still reported (printed) but not held to 0.1 px.
// cornerSubPix's own floor on an ideal, exactly filtered corner is about 0.04 px mean, 0.07-0.09 px
// max.
TEST(SuitScene, GroundTruthCornersAgreeWithTheRenderedImage) {
    struct Case {
        Scenario scenario;
        double t_s;
    };
    for (const Case& c : {Case{Scenario::rest, 0.0}, Case{Scenario::flexion, 1.0}}) {
        const SuitScene& s = scene(c.scenario, false);
        for (int view = 0; view < 2; ++view) {
            const int64_t t_ns = static_cast<int64_t>(c.t_s * kSecondNs);
            const Agreement a = projection_agreement(s, view, t_ns, 0.7);
            const Agreement all = projection_agreement(s, view, t_ns, -1.0);
            const std::string tag = std::string(scenario_name(c.scenario)) + "_t" +
                                    std::to_string(static_cast<int>(c.t_s * 1000)) + "ms_view" +
                                    std::to_string(view);
            std::printf(
                "projection agreement %s: facing cos >= 0.7: n=%d mean %.4f px max %.4f px; "
                "all visible: n=%d mean %.4f px max %.4f px\n",
                tag.c_str(), a.count, a.mean_px, a.max_px, all.count, all.mean_px, all.max_px);
            testing::Test::RecordProperty(tag + "_count", a.count);
            testing::Test::RecordProperty(tag + "_mean_px", std::to_string(a.mean_px));
            testing::Test::RecordProperty(tag + "_max_px", std::to_string(a.max_px));
            EXPECT_GE(a.count, 35) << tag;
            EXPECT_LT(a.mean_px, 0.1) << tag;
            EXPECT_LT(a.max_px, 0.1) << tag;
        }
    }
}

TEST(SuitScene, CornersVisibleAtRest) {
    const auto gt = scene(Scenario::rest, false).ground_truth(0);
    int both = 0, left = 0, right = 0;
    for (const auto& c : gt) {
        left += c.vis_left;
        right += c.vis_right;
        both += c.vis_left && c.vis_right;
    }
    std::printf("rest, 20 mm squares: %zu corners, %d visible left, %d right, %d in both\n",
                gt.size(), left, right, both);
    // A 300 mm arm of radius 40-52 mm carries 15 x ~15 squares of 20 mm; the cameras see the ~150
    // degrees facing them: about 7 x 14 corners.
    EXPECT_GE(both, 70);
    EXPECT_LE(both, 130);

    // A finer suit: the count grows as 1 / square^2; at 7 mm it is in the 600-900 range.
    SceneConfig fine;
    fine.square_mm = 7.0;
    auto s = SuitScene::create(fine);
    ASSERT_TRUE(s.ok()) << s.error().message;
    int fine_both = 0;
    for (const auto& c : s->ground_truth(0))
        fine_both += c.vis_left && c.vis_right;
    std::printf("rest, 7 mm squares: %d visible in both\n", fine_both);
    EXPECT_GE(fine_both, 500);
    EXPECT_LE(fine_both, 1200);
}

TEST(SuitScene, OccluderHidesCornersInOneViewThenBothThenFreesThem) {
    const SuitScene& s = scene(Scenario::occlusion, false);
    const auto rest = s.ground_truth(0);
    const auto rest_ref = scene(Scenario::rest, false).ground_truth(0);
    ASSERT_EQ(rest.size(), rest_ref.size());
    for (size_t i = 0; i < rest.size(); ++i) {  // frame 0 is the rest pose, unoccluded
        EXPECT_EQ(rest[i].vis_left, rest_ref[i].vis_left);
        EXPECT_EQ(rest[i].vis_right, rest_ref[i].vis_right);
    }
    int first_one = -1, first_both = -1, last_hidden = -1, freed_after = -1;
    int max_one = 0, max_both = 0;
    for (int f = 0; f < 360; f += 2) {  // one period of the occluder's sweep (6 s at 60 fps)
        const auto gt = s.ground_truth(f * kFrameNs);
        ASSERT_EQ(gt.size(), rest.size());
        int one = 0, both = 0, lost = 0;
        for (size_t i = 0; i < gt.size(); ++i) {
            if (!(rest[i].vis_left && rest[i].vis_right))
                continue;
            const int hidden = !gt[i].vis_left + !gt[i].vis_right;
            one += hidden == 1;
            both += hidden == 2;
            lost += hidden > 0;
        }
        max_one = std::max(max_one, one);
        max_both = std::max(max_both, both);
        if (one > 0 && first_one < 0)
            first_one = f;
        if (both > 0 && first_both < 0)
            first_both = f;
        if (lost > 0)
            last_hidden = f;
        if (lost == 0 && last_hidden >= 0 && freed_after < 0)
            freed_after = f;
    }
    std::printf(
        "occlusion: hidden in one view from frame %d (max %d corners), in both from frame %d (max "
        "%d), all visible again at frame %d\n",
        first_one, max_one, first_both, max_both, freed_after);
    ASSERT_GE(first_one, 0);
    ASSERT_GE(first_both, 0);
    EXPECT_LT(first_one, first_both);  // the fist covers one view's line of sight first
    EXPECT_GE(max_one, 5);
    EXPECT_GE(max_both, 5);
    EXPECT_GT(freed_after, first_both);
}

TEST(SuitScene, RenderingIsDeterministicAndOrderIndependent) {
    const SuitScene& s = scene(Scenario::occlusion, true);
    const int64_t t1 = 75 * kFrameNs, t2 = 90 * kFrameNs;
    cv::Mat a, b, c;
    s.render(0, t1, 75, a);
    s.render(0, t1, 75, b);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
    s.render(0, t1, 76, c);  // another frame index: other noise, same scene
    EXPECT_GT(cv::norm(a, c, cv::NORM_L1), 0.0);
    EXPECT_LT(cv::mean(cv::abs(cv::Mat1f(a) - cv::Mat1f(c)))[0], 4.0);

    // The same calls in another order, on a scene created afresh, give the same images.
    SceneConfig config = s.config();
    auto fresh = SuitScene::create(config);
    ASSERT_TRUE(fresh.ok());
    cv::Mat r2, l1, r2_first, l1_second;
    s.render(0, t1, 75, l1);
    s.render(1, t2, 90, r2);
    fresh->render(1, t2, 90, r2_first);
    fresh->render(0, t1, 75, l1_second);
    EXPECT_EQ(cv::norm(l1, l1_second, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(r2, r2_first, cv::NORM_INF), 0.0);
    cv::Mat r_same_index;
    s.render(1, t1, 75, r_same_index);  // the views' noise differs for the same frame index
    EXPECT_GT(cv::norm(l1, r_same_index, cv::NORM_L1), 0.0);

    EXPECT_EQ(a.type(), CV_8UC1);
    EXPECT_EQ(a.size(), s.config().image_size);

    const auto g1 = s.ground_truth(t1), g2 = fresh->ground_truth(t1);
    ASSERT_EQ(g1.size(), g2.size());
    for (size_t i = 0; i < g1.size(); ++i) {
        EXPECT_EQ(g1[i].pos_mm, g2[i].pos_mm);
        EXPECT_EQ(g1[i].vis_left, g2[i].vis_left);
        EXPECT_EQ(g1[i].vis_right, g2[i].vis_right);
    }
}

double mean_edge_mm(const CornerMap& grid, const std::vector<std::pair<int, int>>& around) {
    double sum = 0;
    int n = 0;
    for (const auto& [u, v] : around) {
        const auto here = grid.find({u, v});
        for (const auto& next : {std::pair{u + 1, v}, std::pair{u, v + 1}}) {
            const auto there = grid.find(next);
            if (here != grid.end() && there != grid.end()) {
                sum += cv::norm(there->second - here->second);
                ++n;
            }
        }
    }
    return n > 0 ? sum / n : 0.0;
}

TEST(SuitScene, BulgeStretchesTheSuit) {
    const SuitScene& s = scene(Scenario::bulge, false);
    const auto rest = s.ground_truth(0);
    const auto peak = s.ground_truth(2 * kSecondNs);  // the bulge peaks at half its 4 s period
    ASSERT_EQ(rest.size(), peak.size());
    double max_mm = 0;
    size_t at = 0;
    for (size_t i = 0; i < rest.size(); ++i) {
        const double d = cv::norm(peak[i].pos_mm - rest[i].pos_mm);
        if (d > max_mm) {
            max_mm = d;
            at = i;
        }
    }
    // Corners within 1.5 squares of the peak.
    std::vector<std::pair<int, int>> around;
    for (const auto& c : rest) {
        if (std::hypot(c.u - rest[at].u, c.v - rest[at].v) <= 1.5)
            around.emplace_back(c.u, c.v);
    }
    const double square = s.fabric().square_mm;
    const double rest_edge = mean_edge_mm(by_grid(rest), around);
    const double peak_edge = mean_edge_mm(by_grid(peak), around);
    std::printf(
        "bulge: max displacement %.2f mm at (u %d, v %d); mean edge near it %.2f mm at rest, %.2f "
        "mm at the peak (square %.0f mm)\n",
        max_mm, rest[at].u, rest[at].v, rest_edge, peak_edge, square);
    EXPECT_GE(max_mm, 10.0);
    EXPECT_LE(max_mm, 16.0);
    EXPECT_NEAR(rest_edge, square, 0.03 * square);
    EXPECT_GT(peak_edge, 1.05 * square);

    // Rest edges everywhere are the square size (the paper's statistics at rest, section 6.1).
    std::vector<std::pair<int, int>> all;
    for (const auto& c : rest)
        all.emplace_back(c.u, c.v);
    EXPECT_NEAR(mean_edge_mm(by_grid(rest), all), square, 0.03 * square);
}

TEST(SuitScene, FastMotionStaysTrackable) {
    const SuitScene& s = scene(Scenario::fast, false);
    const StereoCalibration& calib = s.calibration();
    std::vector<cv::Point2d> prev;
    double max_px = 0, sum_px = 0;
    int n = 0;
    for (int f = 0; f <= 240; ++f) {
        const auto gt = s.ground_truth(f * kFrameNs);
        std::vector<cv::Point3d> pts;
        for (const auto& c : gt)
            pts.push_back(c.pos_mm);
        const auto px = project(calib, 0, pts);
        if (!prev.empty()) {
            for (size_t i = 0; i < px.size(); ++i) {
                if (gt[i].vis_left) {
                    const double d = cv::norm(px[i] - prev[i]);
                    max_px = std::max(max_px, d);
                    sum_px += d;
                    ++n;
                }
            }
        }
        prev = px;
    }
    std::printf("fast: image motion of visible corners %.2f px/frame mean, %.2f max (60 fps)\n",
                sum_px / n, max_px);
    EXPECT_GE(sum_px / n, 2.0);
    EXPECT_GE(max_px, 6.0);
    EXPECT_LE(max_px, 16.0);
}

TEST(SuitScene, EveryScenarioStartsAtRest) {
    const auto rest = scene(Scenario::rest, false).ground_truth(0);
    for (const std::string& name : scenario_names()) {
        SCOPED_TRACE(name);
        const auto scenario = scenario_from_name(name);
        ASSERT_TRUE(scenario.has_value());
        EXPECT_EQ(scenario_name(*scenario), name);
        if (*scenario == Scenario::stress)
            continue;  // randomised from frame 0 (test_stress.cpp)
        if (*scenario == Scenario::seam)
            continue;  // another suit (closed, its squares stretched): SeamScenario below
        EXPECT_EQ(scene(*scenario, false).fabric().around_squares, 0);  // an open suit
        const auto gt = scene(*scenario, false).ground_truth(0);
        ASSERT_EQ(gt.size(), rest.size());
        for (size_t i = 0; i < gt.size(); ++i) {
            EXPECT_LT(cv::norm(gt[i].pos_mm - rest[i].pos_mm), 1e-9);
            EXPECT_EQ(gt[i].vis_left, rest[i].vis_left);
            EXPECT_EQ(gt[i].vis_right, rest[i].vis_right);
        }
        // ...and moves later (except rest itself).
        const auto later = scene(*scenario, false).ground_truth(kSecondNs);
        double moved = 0;
        for (size_t i = 0; i < gt.size(); ++i)
            moved = std::max(moved, cv::norm(later[i].pos_mm - gt[i].pos_mm));
        if (*scenario == Scenario::rest) {
            EXPECT_EQ(moved, 0.0);
        } else {
            EXPECT_GT(moved, 2.0);
        }
    }
    EXPECT_FALSE(scenario_from_name("walk").has_value());
    EXPECT_EQ(scenario_names().size(), 7u);
}

// ---- The seam scenario: a closed sleeve turning about the arm's axis ----

TEST(SeamScenario, TheGridClosesAroundTheArmWithEveryCornerOnce) {
    const SuitScene& s = scene(Scenario::seam, false);
    const int n = s.fabric().around_squares;
    // 20 mm squares on a mean rest radius of 46.7 mm: 2 pi 46.7 / 20 = 14.7, the nearest even 14.
    EXPECT_EQ(n, 14);
    const auto gt = s.ground_truth(0);
    std::map<int, std::vector<int>> rows;  // u -> its v in order
    for (const GroundTruthCorner& c : gt)
        rows[c.u].push_back(c.v);
    ASSERT_GE(rows.size(), 10u);
    for (const auto& [u, vs] : rows) {
        SCOPED_TRACE(u);
        ASSERT_EQ(static_cast<int>(vs.size()), n);  // N distinct v, none twice: [-N/2, N/2)
        for (int k = 0; k < n; ++k)
            EXPECT_EQ(vs[static_cast<size_t>(k)], -n / 2 + k);
    }
    // Across the seam (v = N/2 - 1 to v = -N/2) the neighbours are one square apart, as they are
    // anywhere else in the row (stretched alike around the ring; the chord of 2 pi / N).
    std::map<std::pair<int, int>, cv::Point3d> at;
    for (const GroundTruthCorner& c : gt)
        at[{c.u, c.v}] = c.pos_mm;
    for (const auto& [u, vs] : rows) {
        SCOPED_TRACE(u);
        const double across = cv::norm(at[{u, n / 2 - 1}] - at[{u, -n / 2}]);
        const double front = cv::norm(at[{u, 0}] - at[{u, 1}]);
        EXPECT_NEAR(across, front, 1e-6 * front);
        EXPECT_GT(across, 0.8 * s.config().square_mm);
        EXPECT_LT(across, 1.3 * s.config().square_mm);
    }
    // The open scenarios' suits stay open.
    EXPECT_EQ(scene(Scenario::rest, false).fabric().around_squares, 0);
}

// The arm turns one way about its own axis: by more than 300 degrees in 120 frames, at 2.75 a
// frame once eased in, measured on the truth itself (a corner's angle about its row's centre).
TEST(SeamScenario, TheArmTurnsMoreThan300DegreesIn120Frames) {
    const SuitScene& s = scene(Scenario::seam, false);
    const int n = s.fabric().around_squares;
    constexpr int kRow = 3;  // upper arm, straight (the seam scenario does not bend the elbow)
    double total_deg = 0, prev_deg = 0, max_step = 0;
    cv::Vec3d e1, e2;  // a fixed frame perpendicular to the axis (which does not move)
    for (int f = 0; f <= 120; ++f) {
        const auto gt = s.ground_truth(f * kFrameNs);
        cv::Point3d centre(0, 0, 0), next(0, 0, 0), corner(0, 0, 0);
        for (const GroundTruthCorner& c : gt) {
            if (c.u == kRow) {
                centre += c.pos_mm * (1.0 / n);
                if (c.v == 0)
                    corner = c.pos_mm;
            }
            if (c.u == kRow + 1)
                next += c.pos_mm * (1.0 / n);
        }
        const cv::Vec3d axis = cv::normalize(cv::Vec3d(next - centre));
        const cv::Vec3d r = cv::Vec3d(corner - centre);
        if (f == 0) {
            e1 = cv::normalize(r - axis * r.dot(axis));
            e2 = axis.cross(e1);
        }
        const double a_deg = std::atan2(r.dot(e2), r.dot(e1)) * 180.0 / CV_PI;
        if (f > 0) {
            double step = a_deg - prev_deg;
            step -= 360.0 * std::round(step / 360.0);
            EXPECT_GT(step, 0.0) << "frame " << f;  // one way only
            total_deg += step;
            max_step = std::max(max_step, std::abs(step));
            if (f <= 2) {
                EXPECT_LT(step, 0.25);  // eased in (0.03, 0.17 degrees)
            }
        }
        prev_deg = a_deg;
    }
    EXPECT_GE(total_deg, 300.0);
    EXPECT_NEAR(max_step, 2.75, 0.01);
    EXPECT_NEAR(seam_roll_deg(120.0 / 60.0), total_deg, 0.05);
    // Both views see the seam's corners at some frame, and lose them again.
    int seam_seen = 0;
    for (int f = 0; f <= 120; f += 4)
        for (const GroundTruthCorner& c : s.ground_truth(f * kFrameNs))
            seam_seen += c.v == -n / 2 && c.vis_left && c.vis_right;
    EXPECT_GT(seam_seen, 0);
}

TEST(SuitScene, CalibrationIsAVergingStereoRig) {
    const SuitScene& s = scene(Scenario::rest, false);
    const StereoCalibration& c = s.calibration();
    EXPECT_EQ(c.image_size, cv::Size(1456, 1088));
    EXPECT_EQ(c.D1.size(), cv::Size(5, 1));
    EXPECT_EQ(c.D2.size(), cv::Size(5, 1));
    EXPECT_LT(cv::norm(c.R.t() * c.R - cv::Matx33d::eye()), 1e-9);
    EXPECT_NEAR(cv::determinant(c.R), 1.0, 1e-9);
    const double baseline = cv::norm(c.T_mm);
    EXPECT_GE(baseline, 120.0);
    EXPECT_LE(baseline, 200.0);
    EXPECT_LT(c.T_mm[0], 0.0);  // the right camera is to the right: x_r = R x_l + T
    // Verging: the optical axes meet about 1 m ahead, where the arm is.
    const cv::Vec3d axis_r = c.R.t() * cv::Vec3d(0, 0, 1);
    EXPECT_LT(axis_r[0], -0.05);
    // Ground-truth corners sit about 1 m from the left camera.
    for (const auto& g : s.ground_truth(0)) {
        if (g.vis_left) {
            EXPECT_NEAR(g.pos_mm.z, 1000.0, 120.0);
        }
    }
    EXPECT_EQ(s.fabric().square_mm, 20.0);
}

TEST(SuitScene, CreateRejectsBadConfigsNamingTheField) {
    const auto expect_bad = [](SceneConfig c, const std::string& field) {
        auto s = SuitScene::create(c);
        ASSERT_FALSE(s.ok()) << field;
        EXPECT_EQ(s.error().code, Errc::invalid_argument);
        EXPECT_NE(s.error().message.find(field), std::string::npos) << s.error().message;
    };
    SceneConfig c;
    c.image_size = cv::Size(0, 1088);
    expect_bad(c, "image_size");
    c = SceneConfig{};
    c.image_size = cv::Size(1456, -1);
    expect_bad(c, "image_size");
    for (double sq : {0.0, -20.0, std::numeric_limits<double>::quiet_NaN(), 1e6}) {
        c = SceneConfig{};
        c.square_mm = sq;
        expect_bad(c, "square_mm");
    }
    c = SceneConfig{};
    c.noise_sigma = -1.0;
    expect_bad(c, "noise_sigma");
    c = SceneConfig{};
    c.noise_sigma = std::numeric_limits<double>::infinity();
    expect_bad(c, "noise_sigma");
    c = SceneConfig{};
    c.blur_sigma_px = -0.5;
    expect_bad(c, "blur_sigma_px");
    c = SceneConfig{};
    c.scenario = static_cast<Scenario>(42);
    expect_bad(c, "scenario");

    // A smaller sensor mode keeps the field of view: intrinsics scale with the width.
    c = SceneConfig{};
    c.image_size = cv::Size(728, 544);
    auto half = SuitScene::create(c);
    ASSERT_TRUE(half.ok()) << half.error().message;
    EXPECT_NEAR(half->calibration().M1(0, 0),
                scene(Scenario::rest, false).calibration().M1(0, 0) / 2, 1e-9);
    cv::Mat img;
    half->render(0, 0, 0, img);
    EXPECT_EQ(img.size(), cv::Size(728, 544));
}

// The docs pictures, on demand: SKINCAP_WRITE_DOCS_IMAGES=<dir>. Circles: visible corners (green
// in both views, yellow in this view only); red crosses: corners this view sees at rest but not now
// (occluded, or turned past the grazing angle by the bulge).
void draw_corners(cv::Mat& bgr, const std::vector<GroundTruthCorner>& gt,
                  const std::vector<GroundTruthCorner>& rest, const StereoCalibration& calib,
                  int view, double scale) {
    constexpr int kShift = 4, kOne = 1 << kShift;  // sub-pixel drawing
    std::vector<cv::Point3d> pts;
    for (const auto& c : gt)
        pts.push_back(c.pos_mm);
    const auto px = project(calib, view, pts);
    for (size_t i = 0; i < gt.size(); ++i) {
        const cv::Point p(cvRound(px[i].x * scale * kOne), cvRound(px[i].y * scale * kOne));
        const int r = 4 * kOne;
        if (visible(gt[i], view)) {
            const bool other = visible(gt[i], 1 - view);
            const cv::Scalar colour = other ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 230, 255);
            cv::circle(bgr, p, r, colour, 1, cv::LINE_AA, kShift);
        } else if (visible(rest[i], view)) {
            const cv::Scalar red(0, 0, 255);
            cv::line(bgr, p + cv::Point(-r, -r), p + cv::Point(r, r), red, 1, cv::LINE_AA, kShift);
            cv::line(bgr, p + cv::Point(-r, r), p + cv::Point(r, -r), red, 1, cv::LINE_AA, kShift);
        }
    }
}

void write_pair(const SuitScene& s, int64_t t_ns, uint64_t frame, const std::string& caption,
                const std::filesystem::path& file) {
    constexpr double kScale = 0.5;
    const auto gt = s.ground_truth(t_ns);
    const auto rest = s.ground_truth(0);
    std::vector<cv::Mat> halves;
    for (int view = 0; view < 2; ++view) {
        cv::Mat img, small, bgr;
        s.render(view, t_ns, frame, img);
        cv::resize(img, small, cv::Size(), kScale, kScale, cv::INTER_AREA);
        cv::cvtColor(small, bgr, cv::COLOR_GRAY2BGR);
        draw_corners(bgr, gt, rest, s.calibration(), view, kScale);
        const std::string label = (view == 0 ? "left: " : "right: ") + caption;
        cv::putText(bgr, label, cv::Point(10, bgr.rows - 12), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                    cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
        halves.push_back(bgr);
    }
    cv::Mat both;
    cv::hconcat(halves, both);
    cv::putText(both,
                "o green: seen by both views   o yellow: by this view only   x red: hidden here, "
                "seen at rest",
                cv::Point(10, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
    ASSERT_TRUE(cv::imwrite(file.string(), both, {cv::IMWRITE_PNG_COMPRESSION, 9})) << file;
}

TEST(SuitScene, WritesDocsImagesWhenAsked) {
    const char* dir = std::getenv("SKINCAP_WRITE_DOCS_IMAGES");
    if (dir == nullptr || *dir == '\0')
        GTEST_SKIP() << "set SKINCAP_WRITE_DOCS_IMAGES=<dir> to write the docs pictures";
    const std::filesystem::path out(dir);
    std::filesystem::create_directories(out);
    write_pair(scene(Scenario::rest, true), 0, 0, "rest, frame 0", out / "rendered_pair.png");
    // The occluder's sweep at a moment where it hides corners in one view and in both.
    const SuitScene& occ = scene(Scenario::occlusion, true);
    const auto rest = occ.ground_truth(0);
    int best_frame = -1, best_score = -1;
    for (int f = 60; f < 120; ++f) {
        const auto gt = occ.ground_truth(f * kFrameNs);
        int one = 0, both = 0;
        for (size_t i = 0; i < gt.size(); ++i) {
            if (!(rest[i].vis_left && rest[i].vis_right))
                continue;
            one += gt[i].vis_left != gt[i].vis_right;
            both += !gt[i].vis_left && !gt[i].vis_right;
        }
        if (std::min(one, 2 * both) > best_score) {
            best_score = std::min(one, 2 * both);
            best_frame = f;
        }
    }
    ASSERT_GE(best_frame, 0);
    std::printf("docs: occlusion picture at frame %d\n", best_frame);
    write_pair(occ, best_frame * kFrameNs, static_cast<uint64_t>(best_frame),
               "occlusion, frame " + std::to_string(best_frame), out / "rendered_occlusion.png");
}

}  // namespace
}  // namespace skincap::core
