// SPDX-License-Identifier: Apache-2.0
// The stress scenario: its parameters come from the seed alone and stay in their ranges, the take's
// calibration carries the distortion the images were rendered with, the roll stays within 4
// degrees a frame and turns new columns of the suit into view, frame 0 shows the front of the
// suit, and the same seed renders the same bytes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "skincap/core/sim/scene.hpp"

namespace skincap::core {
namespace {

constexpr int64_t kFrameNs = 16'666'667;  // 60 fps
constexpr int kSeeds = 50;
constexpr int kFrames = 120;

SuitScene stress_scene(uint64_t seed, bool photometric) {
    SceneConfig config;
    config.scenario = Scenario::stress;
    config.seed = seed;
    config.photometric_effects = photometric;
    auto s = SuitScene::create(config);
    EXPECT_TRUE(s.ok()) << s.error().message;
    return std::move(*s);
}

std::vector<cv::Point2d> project(const StereoCalibration& calib, int view,
                                 const std::vector<cv::Point3d>& pts_mm, bool with_distortion) {
    std::vector<cv::Point2d> px;
    cv::Vec3d rvec;
    cv::Rodrigues(calib.rotation(view), rvec);
    const cv::Mat none = cv::Mat::zeros(1, 5, CV_64F);
    cv::projectPoints(pts_mm, rvec, calib.translation_mm(view), calib.intrinsics(view),
                      with_distortion ? calib.distortion(view) : none, px);
    return px;
}

bool visible(const GroundTruthCorner& c, int view) {
    return view == 0 ? c.vis_left : c.vis_right;
}

TEST(StressScenario, ParametersAreDeterministicAndInTheirRanges) {
    std::set<double> squares;
    int small_res = 0;
    for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
        SCOPED_TRACE(seed);
        const StressParams p = draw_stress_params(seed);
        const StressParams q = draw_stress_params(seed);
        EXPECT_EQ(p.square_mm, q.square_mm);
        EXPECT_EQ(p.k1, q.k1);
        EXPECT_EQ(p.roll_amp_deg, q.roll_amp_deg);
        EXPECT_EQ(p.occluder_start_s, q.occluder_start_s);
        squares.insert(p.square_mm);
        EXPECT_GE(p.square_mm, 15.0);
        EXPECT_LE(p.square_mm, 25.0);
        EXPECT_TRUE(p.image_size == cv::Size(1280, 1024) || p.image_size == cv::Size(1456, 1088));
        small_res += p.image_size.width == 1280;
        EXPECT_GE(p.distance_mm, 700.0);
        EXPECT_LE(p.distance_mm, 1300.0);
        EXPECT_GE(p.blur_sigma_px, 0.5);
        EXPECT_LE(p.blur_sigma_px, 1.3);
        EXPECT_GE(p.noise_sigma, 1.0);
        EXPECT_LE(p.noise_sigma, 4.0);
        for (int v = 0; v < 2; ++v) {
            EXPECT_GE(p.k1[v], -0.3);
            EXPECT_LE(p.k1[v], 0.1);
            EXPECT_LE(std::abs(p.k2[v]), 0.15 * std::abs(p.k1[v]) + 1e-15);
            EXPECT_LE(std::abs(p.p1[v]), 1e-3);
            EXPECT_LE(std::abs(p.p2[v]), 1e-3);
            EXPECT_GE(p.ramp_min[v], 0.6);
            EXPECT_LE(p.ramp_min[v], 0.9);
        }
        EXPECT_NE(p.k1[0], p.k1[1]);  // independent per camera
        EXPECT_GE(p.flex_deg, 0.0);
        EXPECT_LE(p.flex_deg, 50.0);
        EXPECT_LE(p.max_roll_deg_per_frame, 4.0 + 1e-12);
        EXPECT_LE(p.max_shift_px_per_frame, 10.0 + 1e-9);
        EXPECT_GE(p.occluder_start_s, 0.25);  // no occluder at t = 0
        EXPECT_GE(p.occluder_depth_mm, 0.55 * p.distance_mm);
        EXPECT_LE(p.occluder_depth_mm, 0.75 * p.distance_mm);
    }
    EXPECT_EQ(squares.size(), static_cast<size_t>(kSeeds));  // the seed matters
    EXPECT_GT(small_res, 10);                                // both resolutions drawn
    EXPECT_LT(small_res, kSeeds - 10);
}

// The lens model is one-to-one well beyond the image: r (1 + k1 r^2 + k2 r^4) keeps growing out to
// 1.5 times the normalised radius of the image's corners.
TEST(StressScenario, DistortionStaysMonotonicOverTheImage) {
    for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
        SCOPED_TRACE(seed);
        const StressParams p = draw_stress_params(seed);
        const double f = 2900.0 * p.image_size.width / 1456.0;
        const double r_corner = 0.5 * std::hypot(p.image_size.width, p.image_size.height) / f;
        for (int v = 0; v < 2; ++v) {
            for (double r = 0; r <= 1.5 * r_corner; r += 0.01) {
                const double r2 = r * r;
                EXPECT_GT(1.0 + r2 * (3.0 * p.k1[v] + 5.0 * p.k2[v] * r2), 0.3);
            }
        }
    }
}

TEST(StressScenario, TheSceneUsesTheDrawnParameters) {
    const SuitScene s = stress_scene(7, true);
    const StressParams p = draw_stress_params(7);
    ASSERT_TRUE(s.stress_params().has_value());
    EXPECT_EQ(s.stress_params()->square_mm, p.square_mm);
    EXPECT_EQ(s.config().square_mm, p.square_mm);
    EXPECT_EQ(s.fabric().square_mm, p.square_mm);
    EXPECT_EQ(s.config().image_size, p.image_size);
    EXPECT_EQ(s.calibration().image_size, p.image_size);
    EXPECT_EQ(s.config().blur_sigma_px, p.blur_sigma_px);
    EXPECT_EQ(s.config().noise_sigma, p.noise_sigma);
    const double k[2][4] = {{p.k1[0], p.k2[0], p.p1[0], p.p2[0]},
                            {p.k1[1], p.k2[1], p.p1[1], p.p2[1]}};
    for (int v = 0; v < 2; ++v) {
        const cv::Mat& d = s.calibration().distortion(v);
        for (int i = 0; i < 4; ++i)
            EXPECT_EQ(d.at<double>(i), k[v][i]) << "view " << v << " coefficient " << i;
        EXPECT_EQ(d.at<double>(4), 0.0);
    }
    cv::Mat img;
    s.render(0, 0, 0, img);
    EXPECT_EQ(img.size(), p.image_size);

    SceneConfig other;
    other.scenario = Scenario::fast;
    auto fast = SuitScene::create(other);
    ASSERT_TRUE(fast.ok());
    EXPECT_FALSE(fast->stress_params().has_value());
}

// cornerSubPix on the rendered image around each ground-truth corner projected with the take's
// calibration (cv::projectPoints): the rendered corner is where the calibration puts it; where the
// distortion moves a corner by more than half a pixel, the image agrees with the distorted
// projection, not with the undistorted one.
TEST(StressScenario, CalibrationCarriesTheRenderedDistortion) {
    int moved = 0, closer = 0;
    for (uint64_t seed : {1, 2, 3, 4, 5, 6}) {
        const SuitScene s = stress_scene(seed, false);
        const StressParams p = *s.stress_params();
        for (int view = 0; view < 2; ++view) {
            SCOPED_TRACE(testing::Message() << "seed " << seed << " view " << view);
            for (int64_t frame : {0, 30}) {
                const int64_t t_ns = frame * kFrameNs;
                const auto gt = s.ground_truth(t_ns);
                std::vector<cv::Point3d> pts;
                for (const auto& c : gt) {
                    if (visible(c, view))
                        pts.push_back(c.pos_mm);
                }
                ASSERT_GE(pts.size(), 20u);
                const auto px = project(s.calibration(), view, pts, true);
                const auto px0 = project(s.calibration(), view, pts, false);
                std::vector<cv::Point2f> refined;
                for (const auto& q : px)
                    refined.emplace_back(static_cast<float>(q.x + 0.45),
                                         static_cast<float>(q.y - 0.35));
                cv::Mat img;
                s.render(view, t_ns, static_cast<uint64_t>(frame), img);
                cv::cornerSubPix(
                    img, refined, cv::Size(5, 5), cv::Size(-1, -1),
                    cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
                std::vector<double> err;
                double shift_max = 0;
                for (size_t i = 0; i < px.size(); ++i) {
                    const double e = std::hypot(refined[i].x - px[i].x, refined[i].y - px[i].y);
                    const double e0 = std::hypot(refined[i].x - px0[i].x, refined[i].y - px0[i].y);
                    const double shift = std::hypot(px0[i].x - px[i].x, px0[i].y - px[i].y);
                    err.push_back(e);
                    shift_max = std::max(shift_max, shift);
                    if (shift > 0.5) {
                        ++moved;
                        closer += e < e0;
                    }
                }
                std::sort(err.begin(), err.end());
                const double median = err[err.size() / 2];
                std::printf(
                    "seed %llu view %d frame %lld: k1 %.3f, %zu corners, median %.3f px, "
                    "90%% %.3f px; the distortion moves them up to %.2f px\n",
                    (unsigned long long)seed, view, (long long)frame, p.k1[view], err.size(),
                    median, err[err.size() * 9 / 10], shift_max);
                EXPECT_LT(median, 0.15);
                EXPECT_LT(err[err.size() * 9 / 10], 0.3);
            }
        }
    }
    std::printf(
        "corners moved > 0.5 px by the distortion: %d, nearer the distorted projection: "
        "%d\n",
        moved, closer);
    EXPECT_GE(moved, 50);
    EXPECT_GE(closer, moved * 95 / 100);
}

TEST(StressScenario, RollStaysWithinFourDegreesAFrameAndReverses) {
    int wide = 0;
    for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
        SCOPED_TRACE(seed);
        const StressParams p = draw_stress_params(seed);
        EXPECT_EQ(stress_roll_deg(p, 0.0), 0.0);
        double lo = 0, hi = 0, max_rate = 0;
        int reversals = 0;
        double prev_rate = 0;
        for (int k = 1; k < kFrames; ++k) {
            const double r = stress_roll_deg(p, k / 60.0);
            const double rate = r - stress_roll_deg(p, (k - 1) / 60.0);
            max_rate = std::max(max_rate, std::abs(rate));
            if (k > 1 && rate * prev_rate < 0)
                ++reversals;
            prev_rate = rate;
            lo = std::min(lo, r);
            hi = std::max(hi, r);
        }
        EXPECT_LE(max_rate, 4.0 + 1e-9);
        EXPECT_GE(reversals, 1);
        wide += hi - lo >= 60.0;
        EXPECT_LE(hi - lo, 160.0);
    }
    std::printf("roll span over %d frames >= 60 degrees: %d of %d seeds\n", kFrames, wide, kSeeds);
    EXPECT_GE(wide, kSeeds * 6 / 10);
}

// Frame 0 shows the front of the suit to both cameras, unoccluded; the roll turns columns of the
// suit (v, around the arm) into view that frame 0 did not show: at least 2, or all the suit has on
// the side it turns to (the suit ends at |v| = v_half - 1, short of the seam at the back). At the
// end of the take the visible corners differ from frame 0's (by at least a few).
TEST(StressScenario, FrontFacesTheRigAtFrameZeroAndRollTurnsNewColumnsIntoView) {
    using UV = std::pair<int, int>;
    const auto seen = [](const std::vector<GroundTruthCorner>& gt) {
        std::set<UV> out;
        for (const auto& c : gt) {
            if (c.vis_left && c.vis_right)
                out.insert({c.u, c.v});
        }
        return out;
    };
    for (uint64_t seed : {1, 2, 3, 4, 5, 6}) {
        SCOPED_TRACE(seed);
        const SuitScene s = stress_scene(seed, false);
        const auto gt0 = s.ground_truth(0);
        const std::set<UV> seen0 = seen(gt0);
        std::set<int> cols0;
        int v_min = 0, v_max = 0;
        for (const auto& c : gt0) {
            v_min = std::min(v_min, c.v);
            v_max = std::max(v_max, c.v);
        }
        for (const UV& c : seen0)
            cols0.insert(c.second);
        ASSERT_FALSE(cols0.empty());
        EXPECT_GE(seen0.size(), 40u);
        EXPECT_LE(*cols0.begin(), 0);  // the front (v = 0) faces the rig
        EXPECT_GE(*cols0.rbegin(), 0);
        int new_cols_max = 0;
        size_t changed_end = 0;
        for (int f = 10; f <= kFrames; f += 10) {
            const int frame = std::min(f, kFrames - 1);
            const std::set<UV> now = seen(s.ground_truth(frame * kFrameNs));
            std::set<int> fresh;
            for (const UV& c : now) {
                if (!cols0.count(c.second))
                    fresh.insert(c.second);
            }
            new_cols_max = std::max(new_cols_max, static_cast<int>(fresh.size()));
            if (frame == kFrames - 1) {
                for (const UV& c : now)
                    changed_end += !seen0.count(c);
                for (const UV& c : seen0)
                    changed_end += !now.count(c);
            }
        }
        const int available =
            std::max(v_max - *cols0.rbegin(), *cols0.begin() - v_min);  // on the wider side
        std::printf(
            "seed %llu: frame 0 %zu corners in both views over %zu columns (suit %d..%d); "
            "new columns at most %d; at the end %zu corners in or out of view\n",
            (unsigned long long)seed, seen0.size(), cols0.size(), v_min, v_max, new_cols_max,
            changed_end);
        EXPECT_GE(new_cols_max, std::min(2, available));
        EXPECT_GE(new_cols_max, 1);
        EXPECT_GE(changed_end, 5u);  // the roll may have swung most of the way back
    }
}

TEST(StressScenario, SameSeedSameImagesOtherSeedOtherImages) {
    const SuitScene a = stress_scene(11, true), b = stress_scene(11, true);
    const SuitScene c = stress_scene(12, true);
    for (int64_t frame : {0, 45}) {
        for (int view = 0; view < 2; ++view) {
            cv::Mat ia, ib, ic;
            a.render(view, frame * kFrameNs, static_cast<uint64_t>(frame), ia);
            b.render(view, frame * kFrameNs, static_cast<uint64_t>(frame), ib);
            c.render(view, frame * kFrameNs, static_cast<uint64_t>(frame), ic);
            ASSERT_EQ(ia.size(), ib.size());
            EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0.0);
            EXPECT_TRUE(ia.size() != ic.size() || cv::norm(ia, ic, cv::NORM_INF) > 0.0);
        }
        const auto ga = a.ground_truth(frame * kFrameNs), gb = b.ground_truth(frame * kFrameNs);
        ASSERT_EQ(ga.size(), gb.size());
        for (size_t i = 0; i < ga.size(); ++i) {
            EXPECT_EQ(ga[i].pos_mm, gb[i].pos_mm);
            EXPECT_EQ(ga[i].vis_left, gb[i].vis_left);
        }
    }
}

}  // namespace
}  // namespace skincap::core
