// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/io/rest_model_file.hpp"
#include "skincap/core/track/rest_model.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

namespace skincap::core {
namespace {

StereoCalibration rig() {
    StereoCalibration c;
    c.image_size = {1456, 1088};
    c.M1 = cv::Matx33d(2400, 0, 728, 0, 2400, 544, 0, 0, 1);
    c.M2 = cv::Matx33d(2400, 0, 728, 0, 2400, 544, 0, 0, 1);
    c.D1 = (cv::Mat_<double>(1, 5) << -0.05, 0.02, 0, 0, 0);
    c.D2 = (cv::Mat_<double>(1, 5) << -0.05, 0.02, 0, 0, 0);
    cv::Mat R;
    cv::Rodrigues(cv::Vec3d(0, -0.15, 0), R);  // right camera verges on the arm
    c.R = cv::Matx33d(R);
    c.T_mm = cv::Vec3d(-150, 0, 11);
    return c;
}

struct Truth {
    std::array<std::vector<LatticePoint>, 2> corners;
    std::array<std::vector<cv::Point2i>, 2> grid;  // true (U,V) per detected corner
    std::map<std::pair<int, int>, cv::Point3d> pos;
};

// A horizontal half-cylinder (radius 50 mm, 1 m away) covered with 20 mm squares: the arm at rest.
Truth make_scene(const StereoCalibration& c, double square_mm) {
    Truth t;
    const double radius = 50, z0 = 1000;
    for (int U = -7; U <= 7; ++U) {
        for (int V = -3; V <= 3; ++V) {
            const double ang = V * square_mm / radius;
            t.pos[{U, V}] =
                cv::Point3d(U * square_mm, -radius * std::sin(ang), z0 - radius * std::cos(ang));
        }
    }
    for (int v = 0; v < 2; ++v) {
        std::vector<cv::Point3d> X;
        std::vector<cv::Point2i> g;
        for (const auto& [k, p] : t.pos)
            X.push_back(p), g.push_back({k.first, k.second});
        cv::Vec3d rvec;
        cv::Rodrigues(cv::Mat(c.rotation(v)), rvec);
        std::vector<cv::Point2d> px;
        cv::projectPoints(X, rvec, cv::Vec3d(c.translation_mm(v)), cv::Mat(c.intrinsics(v)),
                          c.distortion(v), px);
        for (size_t i = 0; i < px.size(); ++i) {
            t.corners[size_t(v)].push_back(
                {cv::Point2f(px[i]), int8_t(((g[i].x + g[i].y) & 1) ? 1 : -1)});
            t.grid[size_t(v)].push_back(g[i]);
        }
    }
    return t;
}

TEST(RestModel, RegistersTheViewsAndTriangulates) {
    const StereoCalibration c = rig();
    const Truth t = make_scene(c, 20);
    RestDiagnostics diag;
    auto m = build_rest_model(t.corners, c, 20, {}, &diag);
    ASSERT_TRUE(m.ok()) << m.error().message;
    EXPECT_EQ(m->topology->vertex_count(), t.pos.size());
    EXPECT_LT(diag.median_epipolar_px, 1e-3);
    EXPECT_LT(diag.runner_up_score, 0.8 * diag.best_score);
    // Every vertex lands on the true corner of one rigid relabelling of the grid.
    double worst = 0;
    for (size_t i = 0; i < m->rest_pos_mm.size(); ++i) {
        double best = 1e9;
        for (const auto& [k, p] : t.pos)
            best = std::min(best, cv::norm(cv::Point3d(m->rest_pos_mm[i]) - p));
        worst = std::max(worst, best);
    }
    EXPECT_LT(worst, 0.01);
    // Neighbours in the model are neighbours on the fabric: all edges ~ one square.
    EXPECT_NEAR(m->mu_mm, 20.0, 0.2);
    EXPECT_LT(m->sigma_mm, 0.3);
}

TEST(RestModel, SavesAndLoads) {
    const StereoCalibration c = rig();
    const Truth t = make_scene(c, 20);
    auto m = build_rest_model(t.corners, c, 20, {});
    ASSERT_TRUE(m.ok()) << m.error().message;
    const auto file = std::filesystem::temp_directory_path() / "skincap-rest-model-test.yml";
    ASSERT_TRUE(save_rest_model(file, *m).ok());
    auto back = load_rest_model(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_EQ(back->topology->grid_uv, m->topology->grid_uv);
    EXPECT_EQ(back->rest_pos_mm, m->rest_pos_mm);
    EXPECT_EQ(back->rest_px[1], m->rest_px[1]);
    EXPECT_EQ(back->polarity[0], m->polarity[0]);
    EXPECT_DOUBLE_EQ(back->mu_mm, m->mu_mm);
    EXPECT_EQ(back->topology->quads, m->topology->quads);
    EXPECT_EQ(back->topology->period, cv::Point2i(0, 0));
    {  // an open fabric's file has no period key (as before it existed)
        std::ifstream in(file);
        const std::string text((std::istreambuf_iterator<char>(in)), {});
        EXPECT_EQ(text.find("grid_period"), std::string::npos);
    }
    // A damaged file names the key.
    {
        cv::FileStorage fs(file.string(), cv::FileStorage::WRITE);
        fs << "skincap_rest_model_version" << 1 << "square_mm" << 20.0;
    }
    auto bad = load_rest_model(file);
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.error().message.find("mu_mm"), std::string::npos) << bad.error().message;
    std::filesystem::remove(file);
    EXPECT_EQ(load_rest_model(file).error().code, Errc::not_found);
}

// A sleeve closed on itself: the rest grid made periodic along u with its own width, so that
// the last column meets the first across the seam.
TEST(RestModel, SavesAndLoadsAPeriodicGrid) {
    const StereoCalibration c = rig();
    const Truth t = make_scene(c, 20);
    auto m = build_rest_model(t.corners, c, 20, {});
    ASSERT_TRUE(m.ok()) << m.error().message;
    const auto& g = m->topology->grid_uv;
    int u0 = g[0].x, u1 = g[0].x;
    for (const auto& p : g)
        u0 = std::min(u0, p.x), u1 = std::max(u1, p.x);
    const cv::Point2i period{u1 - u0 + 1, 0};
    ASSERT_GE(period.x, kMinGridPeriod);
    const size_t open_quads = m->topology->quads.size();
    m->topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(g, period));
    ASSERT_GT(m->topology->quads.size(), open_quads);  // the seam's
    const auto file = std::filesystem::temp_directory_path() / "skincap-rest-model-periodic.yml";
    ASSERT_TRUE(save_rest_model(file, *m).ok());
    auto back = load_rest_model(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_EQ(back->topology->period, period);
    EXPECT_EQ(back->topology->grid_uv, m->topology->grid_uv);
    EXPECT_EQ(back->topology->quads, m->topology->quads);
    EXPECT_EQ(back->topology->neighbours, m->topology->neighbours);

    std::string text;
    {
        std::ifstream in(file);
        text.assign((std::istreambuf_iterator<char>(in)), {});
    }
    const size_t at = text.find("grid_period:");
    ASSERT_NE(at, std::string::npos);
    const size_t eol = text.find('\n', at);
    auto fails_with = [&](const std::string& value, const std::string& what) {
        std::string bad = text;
        bad.replace(at, eol - at, "grid_period: " + value);
        std::ofstream(file) << bad;
        auto r = load_rest_model(file);
        ASSERT_FALSE(r.ok()) << value;
        EXPECT_NE(r.error().message.find(file.string()), std::string::npos);
        EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
    };
    fails_with("[ 2, 0 ]", "'grid_period'");
    fails_with("[ " + std::to_string(period.x) + ", -3 ]", "'grid_period'");
    fails_with("[ " + std::to_string(period.x) + " ]", "'grid_period'");
    fails_with("[ 8.5, 0 ]", "'grid_period'");
    fails_with("7", "'grid_period'");
    // One column narrower: the last column falls on the first.
    fails_with("[ " + std::to_string(period.x - 1) + ", 0 ]", "repeated");
    std::filesystem::remove(file);
}

TEST(RestModel, WrongSquareSizeOrNoFabricFails) {
    const StereoCalibration c = rig();
    const Truth t = make_scene(c, 20);
    // The fabric says 60 mm squares: no offset fits.
    auto wrong = build_rest_model(t.corners, c, 60, {});
    ASSERT_FALSE(wrong.ok());
    EXPECT_NE(wrong.error().message.find("do not fit"), std::string::npos) << wrong.error().message;
    EXPECT_EQ(rest_failure(wrong.error()), RestFailure::registration_failed);
    std::array<std::vector<LatticePoint>, 2> none;
    auto empty = build_rest_model(none, c, 20, {});
    ASSERT_FALSE(empty.ok());
    EXPECT_NE(empty.error().message.find("left view: no fabric"), std::string::npos)
        << empty.error().message;
    EXPECT_EQ(rest_failure(empty.error()), RestFailure::no_fabric);
}

// close_around finds the axis that goes around a sleeve from the rest pose's 3D grid lines and
// sets the topology's period there; a flat patch, a period too small for the rest lattice, or one
// below 3 is refused.
TEST(RestModel, CloseAroundPicksTheAxisThatTurns) {
    auto sleeve = [](bool around_v, double radius_mm, int span, int rows) {
        RestModel m;
        std::vector<cv::Point2i> uv;
        for (int a = -2; a < span - 2; ++a)
            for (int b = 0; b < rows; ++b) {
                const double th = a * 20.0 / 45.0;  // 20 mm squares on a 45 mm sleeve
                uv.push_back(around_v ? cv::Point2i(b, a) : cv::Point2i(a, b));
                m.rest_pos_mm.emplace_back(
                    radius_mm > 0 ? float(radius_mm * std::sin(th)) : float(a * 20.0),
                    float(b * 20.0),
                    radius_mm > 0 ? float(1000.0 - radius_mm * std::cos(th)) : 1000.f);
            }
        m.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(uv));
        return m;
    };
    RestModel u_round = sleeve(false, 45.0, 7, 6);
    ASSERT_TRUE(close_around(u_round, 14));
    EXPECT_EQ(u_round.topology->period, cv::Point2i(14, 0));
    RestModel v_round = sleeve(true, 45.0, 7, 6);
    ASSERT_TRUE(close_around(v_round, 14));
    EXPECT_EQ(v_round.topology->period, cv::Point2i(0, 14));
    RestModel open = sleeve(false, 45.0, 7, 6);
    ASSERT_TRUE(close_around(open, 0));
    EXPECT_EQ(open.topology->period, cv::Point2i(0, 0));

    RestModel flat = sleeve(false, 0.0, 7, 6);
    auto e = close_around(flat, 14);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("unclear"), std::string::npos) << e.error().message;
    RestModel wide = sleeve(false, 45.0, 7, 6);
    e = close_around(wide, 6);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("spans 7"), std::string::npos) << e.error().message;
    EXPECT_FALSE(close_around(wide, 2));
    // 14 squares around by the lines' turn (20 mm on 45 mm): 30 is another fabric.
    RestModel other = sleeve(false, 45.0, 7, 6);
    e = close_around(other, 30);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("about 14 squares around"), std::string::npos)
        << e.error().message;
    EXPECT_TRUE(close_around(other, 16));
}

}  // namespace
}  // namespace skincap::core
