// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/triangulation.hpp"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include "test_rig.hpp"

namespace skincap::core {
namespace {

using test::test_rig;

cv::Point2d project(const StereoCalibration& c, int view, const cv::Point3d& X) {
    cv::Vec3d rvec;
    cv::Rodrigues(cv::Mat(c.rotation(view)), rvec);
    std::vector<cv::Point2d> out;
    cv::projectPoints(std::vector<cv::Point3d>{X}, rvec, cv::Vec3d(c.translation_mm(view)),
                      cv::Mat(c.intrinsics(view)), c.distortion(view), out);
    return out[0];
}

TEST(Triangulation, RecoversPointsFromTwoDistortedViews) {
    const StereoCalibration c = test_rig();
    const NormalizedView views[2] = {normalized_view(c, 0), normalized_view(c, 1)};
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> xy(-150, 150), z(850, 1150);
    double worst_mm = 0;
    for (int i = 0; i < 500; ++i) {
        const cv::Point3d X(xy(rng), xy(rng), z(rng));
        std::vector<cv::Point2d> l{project(c, 0, X)}, r{project(c, 1, X)};
        normalize_points(c, 0, l);
        normalize_points(c, 1, r);
        const cv::Point2d pts[2] = {l[0], r[0]};
        cv::Point3d got;
        ASSERT_TRUE(triangulate_dlt(views, pts, 2, got));
        worst_mm = std::max(worst_mm, cv::norm(got - X));
    }
    // Exact data: only undistortion's iterative solve and rounding remain.
    EXPECT_LT(worst_mm, 1e-3);
}

TEST(Triangulation, UsesAllNViews) {
    // A third view; one view's point perturbed: three views average the error down.
    StereoCalibration c = test_rig();
    NormalizedView views[3] = {normalized_view(c, 0), normalized_view(c, 1), normalized_view(c, 1)};
    views[2].P(0, 3) = 150;  // a camera 150 mm to the right of the left one, no rotation
    views[2].P(1, 3) = 0;
    views[2].P(2, 3) = 0;
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k)
            views[2].P(r, k) = r == k ? 1 : 0;
    const cv::Point3d X(20, -30, 1000);
    auto nproj = [&](const cv::Matx34d& P) {
        const cv::Vec4d h(X.x, X.y, X.z, 1);
        const cv::Vec3d y = P * h;
        return cv::Point2d(y[0] / y[2], y[1] / y[2]);
    };
    cv::Point2d pts[3] = {nproj(views[0].P), nproj(views[1].P), nproj(views[2].P)};
    cv::Point3d got;
    ASSERT_TRUE(triangulate_dlt(views, pts, 3, got));
    EXPECT_LT(cv::norm(got - X), 1e-6);
    const double shift = 0.5 / 2400;  // half a pixel in view 0
    pts[0].x += shift;
    cv::Point3d two, three;
    ASSERT_TRUE(triangulate_dlt(views, pts, 2, two));
    ASSERT_TRUE(triangulate_dlt(views, pts, 3, three));
    EXPECT_LT(cv::norm(three - X), cv::norm(two - X));
}

// The DLT by a full SVD of A (OpenCV's), the reference for the fast eigenvector solve.
cv::Point3d svd_dlt(const NormalizedView* views, const cv::Point2d* x, int n) {
    cv::Mat A(2 * n, 4, CV_64F);
    for (int i = 0; i < n; ++i)
        for (int k = 0; k < 2; ++k)
            for (int c = 0; c < 4; ++c)
                A.at<double>(2 * i + k, c) =
                    (c == 3 ? 1e-3 : 1.0) *  // the same column scaling as triangulate_dlt
                    ((k == 0 ? x[i].x : x[i].y) * views[i].P(2, c) - views[i].P(k, c));
    cv::Mat sv, u, vt;
    cv::SVD::compute(A, sv, u, vt, cv::SVD::FULL_UV);
    const cv::Mat X = vt.row(3);
    const double w = X.at<double>(3) * 1e-3;
    return {X.at<double>(0) / w, X.at<double>(1) / w, X.at<double>(2) / w};
}

TEST(Triangulation, MatchesAFullSvdOnNoisyRays) {
    // Noise up to a few pixels (rays that miss each other), two and three views.
    StereoCalibration c = test_rig();
    NormalizedView views[3] = {normalized_view(c, 0), normalized_view(c, 1), normalized_view(c, 0)};
    views[2].P(0, 3) = 80;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> xy(-150, 150), z(850, 1150);
    std::normal_distribution<double> noise(0, 2.0 / 2400);
    double worst_mm = 0;
    for (int i = 0; i < 300; ++i) {
        const cv::Point3d X(xy(rng), xy(rng), z(rng));
        cv::Point2d pts[3];
        for (int v = 0; v < 3; ++v) {
            const cv::Vec3d y = views[v].P * cv::Vec4d(X.x, X.y, X.z, 1);
            pts[v] = {y[0] / y[2] + noise(rng), y[1] / y[2] + noise(rng)};
        }
        for (int n = 2; n <= 3; ++n) {
            cv::Point3d got;
            ASSERT_TRUE(triangulate_dlt(views, pts, size_t(n), got));
            worst_mm = std::max(worst_mm, cv::norm(got - svd_dlt(views, pts, n)));
        }
    }
    EXPECT_LT(worst_mm, 1e-6);
}

TEST(Triangulation, RejectsDegenerateInput) {
    const StereoCalibration c = test_rig();
    const NormalizedView views[2] = {normalized_view(c, 0), normalized_view(c, 0)};
    const cv::Point2d pts[2] = {{0.01, 0.02}, {0.01, 0.02}};
    cv::Point3d got;
    EXPECT_FALSE(triangulate_dlt(views, pts, 1, got));  // one view
    EXPECT_FALSE(triangulate_dlt(views, pts, 2, got));  // the same camera twice: no baseline
    // Behind the cameras: rays that meet at negative depth.
    const NormalizedView lr[2] = {normalized_view(c, 0), normalized_view(c, 1)};
    const cv::Point3d X(0, 0, -1000);
    const cv::Vec3d a = lr[0].P * cv::Vec4d(X.x, X.y, X.z, 1),
                    b = lr[1].P * cv::Vec4d(X.x, X.y, X.z, 1);
    const cv::Point2d back[2] = {{a[0] / a[2], a[1] / a[2]}, {b[0] / b[2], b[1] / b[2]}};
    EXPECT_FALSE(triangulate_dlt(lr, back, 2, got));
}

}  // namespace
}  // namespace skincap::core
