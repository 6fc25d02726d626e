// SPDX-License-Identifier: Apache-2.0
// Hole filling (paper 6.4) on synthetic lattices with known motion, and on one tracked simulated
// scenario measured the paper's way (visible vertices hidden, filled, compared with their
// triangulated positions).
#include "skincap/core/track/hole_filling.hpp"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "skincap/core/sim/scene.hpp"
#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/tracker.hpp"

// Counts allocations, to check that a warm HoleFiller allocates nothing.
static std::atomic<uint64_t> g_allocations{0};
void* operator new(std::size_t size) {
    ++g_allocations;
    if (void* p = std::malloc(size ? size : 1))
        return p;
    throw std::bad_alloc();
}
// GCC takes the replaced pair for a mismatch (malloc inside operator new, free here).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}
#pragma GCC diagnostic pop

namespace skincap::core {
namespace {

constexpr double kSquare = 20.0;

MeshTopology grid(int w, int h) {
    std::vector<cv::Point2i> uv;
    for (int u = 0; u < w; ++u)
        for (int v = 0; v < h; ++v)
            uv.emplace_back(u, v);
    return MeshTopology::from_grid(std::move(uv));
}

std::vector<cv::Point3f> plane(const MeshTopology& t) {
    std::vector<cv::Point3f> p;
    for (const cv::Point2i& g : t.grid_uv)  // tilted plane, 1 m away
        p.emplace_back(float(kSquare * g.x), float(kSquare * 0.8 * g.y),
                       float(1000 + 6.0 * g.x - 4.0 * g.y));
    return p;
}

std::vector<cv::Point3f> cylinder(const MeshTopology& t, double radius_mm = 45) {
    std::vector<cv::Point3f> p;
    for (const cv::Point2i& g : t.grid_uv) {  // u along the axis (x), v around it
        const double a = kSquare * g.y / radius_mm;
        p.emplace_back(float(kSquare * g.x), float(radius_mm * std::sin(a)),
                       float(900 - radius_mm * std::cos(a)));
    }
    return p;
}

std::vector<cv::Point3f> moved(const std::vector<cv::Point3f>& p, const Eigen::Matrix3d& r,
                               const Eigen::Vector3d& t) {
    std::vector<cv::Point3f> out;
    for (const cv::Point3f& q : p) {
        const Eigen::Vector3d x = r * Eigen::Vector3d(q.x, q.y, q.z) + t;
        out.emplace_back(float(x.x()), float(x.y()), float(x.z()));
    }
    return out;
}

int index_of(const MeshTopology& t, int u, int v) {
    for (size_t i = 0; i < t.vertex_count(); ++i)
        if (t.grid_uv[i] == cv::Point2i(u, v))
            return int(i);
    return -1;
}

// Hides a w x h block at (u0, v0) and a single vertex at (su, sv).
std::vector<uint8_t> known_except(const MeshTopology& t, int u0, int v0, int w, int h, int su,
                                  int sv) {
    std::vector<uint8_t> k(t.vertex_count(), 1);
    for (int u = u0; u < u0 + w; ++u)
        for (int v = v0; v < v0 + h; ++v)
            k[size_t(index_of(t, u, v))] = 0;
    k[size_t(index_of(t, su, sv))] = 0;
    return k;
}

struct Errors {
    double max_mm = 0, mean_mm = 0;
    size_t filled = 0;
};

// Fills cur (with the hidden vertices scrambled first) and compares with the truth.
Errors fill_and_compare(const MeshTopology& t, FillMethod m, const std::vector<cv::Point3f>& prev,
                        const std::vector<cv::Point3f>& truth, const std::vector<uint8_t>& known) {
    std::vector<cv::Point3f> cur = truth;
    for (size_t i = 0; i < cur.size(); ++i)
        if (!known[i])
            cur[i] = {-1e4f, 5e3f, 0};
    std::vector<uint8_t> filled;
    const std::vector<uint8_t> prev_known(t.vertex_count(), 1);
    auto n = fill_holes(t, m, prev, prev_known, cur, known, filled);
    EXPECT_TRUE(n.ok());
    Errors e;
    if (!n.ok())
        return e;
    e.filled = *n;
    size_t count = 0;
    for (size_t i = 0; i < cur.size(); ++i) {
        EXPECT_EQ(filled[i], known[i] ? 0 : 1) << i;
        if (known[i]) {
            EXPECT_EQ(cur[i], truth[i]) << "known vertex " << i << " changed";
            continue;
        }
        const double d = cv::norm(cur[i] - truth[i]);
        e.max_mm = std::max(e.max_mm, d);
        e.mean_mm += d;
        ++count;
    }
    e.mean_mm /= double(std::max<size_t>(count, 1));
    EXPECT_EQ(e.filled, count);
    return e;
}

constexpr FillMethod kMethods[] = {FillMethod::si, FillMethod::atd, FillMethod::tti};

TEST(HoleFilling, NamesRoundTrip) {
    for (FillMethod m : kMethods) {
        auto parsed = fill_method_from_name(fill_method_name(m));
        ASSERT_TRUE(parsed.ok());
        EXPECT_EQ(*parsed, m);
    }
    auto bad = fill_method_from_name("spline");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.error().message.find("spline"), std::string::npos);
}

TEST(HoleFilling, StaticPlaneIsExactForEveryMethod) {
    const MeshTopology t = grid(9, 8);
    const auto p = plane(t);
    const auto known = known_except(t, 2, 2, 3, 3, 6, 5);
    for (FillMethod m : kMethods) {
        const Errors e = fill_and_compare(t, m, p, p, known);
        EXPECT_EQ(e.filled, 10u) << fill_method_name(m);
        EXPECT_LT(e.max_mm, 2e-3) << fill_method_name(m);
    }
}

TEST(HoleFilling, TranslationIsExactForAtdAndTtiNotForSiOnACylinder) {
    const MeshTopology t = grid(9, 8);
    const auto prev = cylinder(t);
    const auto cur = moved(prev, Eigen::Matrix3d::Identity(), {3.0, -2.0, 4.5});
    const auto known = known_except(t, 2, 2, 3, 3, 6, 5);
    EXPECT_LT(fill_and_compare(t, FillMethod::atd, prev, cur, known).max_mm, 1e-3);
    EXPECT_LT(fill_and_compare(t, FillMethod::tti, prev, cur, known).max_mm, 1e-3);
    // si cuts the chord of the curved surface: millimetres.
    EXPECT_GT(fill_and_compare(t, FillMethod::si, prev, cur, known).mean_mm, 0.3);
}

TEST(HoleFilling, RigidMotionIsExactForTtiOnly) {
    const MeshTopology t = grid(9, 8);
    const auto prev = cylinder(t);
    // 6 degrees about a skew axis through a point 300 mm away, and a translation: one step of a
    // fast limb.
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(6.0 * M_PI / 180, Eigen::Vector3d(0.3, 1.0, 0.4).normalized())
            .toRotationMatrix();
    const Eigen::Vector3d c(80, 300, 700);
    const auto cur = moved(prev, r, c - r * c + Eigen::Vector3d(2, 1, -1));
    const auto known = known_except(t, 2, 2, 3, 3, 6, 5);
    const Errors tti = fill_and_compare(t, FillMethod::tti, prev, cur, known);
    const Errors atd = fill_and_compare(t, FillMethod::atd, prev, cur, known);
    EXPECT_LT(tti.max_mm, 1e-3);
    // atd carries the t-1 offsets unturned: off by about the rotation angle times the offset.
    EXPECT_GT(atd.max_mm, 0.5);
    EXPECT_GT(atd.mean_mm, 100 * tti.mean_mm);
}

TEST(HoleFilling, HoleOnTheBorderAndALargeHole) {
    // A hole cut into the lattice's border, 4 rings deep: filled from its inner edge, tti still
    // exact for a rigid motion, si exact on a plane.
    const MeshTopology t = grid(12, 10);
    std::vector<uint8_t> known(t.vertex_count(), 1);
    size_t hidden = 0;
    for (size_t i = 0; i < t.vertex_count(); ++i) {
        const cv::Point2i g = t.grid_uv[i];
        if (g.x >= 3 && g.x <= 9 && g.y <= 3)
            known[i] = 0, ++hidden;
    }
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(0.08, Eigen::Vector3d(1, 0.2, 0).normalized()).toRotationMatrix();
    const auto prev = cylinder(t);
    const auto cur = moved(prev, r, {1, 2, 3});
    const Errors tti = fill_and_compare(t, FillMethod::tti, prev, cur, known);
    EXPECT_EQ(tti.filled, hidden);
    EXPECT_LT(tti.max_mm, 2e-3);
    const auto p = plane(t);
    EXPECT_LT(fill_and_compare(t, FillMethod::si, p, p, known).max_mm, 0.05);
}

TEST(HoleFilling, UnknownPreviousPositionFallsBackToNeighbourMean) {
    const MeshTopology t = grid(5, 5);
    const auto prev = cylinder(t);
    auto cur = moved(prev, Eigen::Matrix3d::Identity(), {5, 0, 0});
    const auto truth = cur;
    std::vector<uint8_t> known(t.vertex_count(), 1), prev_known(t.vertex_count(), 1);
    const size_t c = size_t(index_of(t, 2, 2));
    known[c] = 0;
    prev_known[c] = 0;
    std::vector<uint8_t> filled;
    for (FillMethod m : {FillMethod::atd, FillMethod::tti}) {
        cur[c] = {};
        auto n = fill_holes(t, m, prev, prev_known, cur, known, filled);
        ASSERT_TRUE(n.ok());
        EXPECT_EQ(*n, 1u);
        cv::Point3f mean{};
        for (int32_t j : t.neighbours[c])
            mean += truth[size_t(j)] * 0.25f;
        EXPECT_LT(cv::norm(cur[c] - mean), 1e-3);
    }
}

// A hidden vertex whose t-1 position is many squares from a source's (it was hidden long, beside a
// vertex that just joined across a closed sleeve's seam) does not carry that offset over: it is
// filled by continuing the grid lines through its known neighbours, about where it is, instead of
// 200 mm off as the stale offset would put it.
TEST(HoleFilling, AStaleOffsetIsLeftOutAndTheLinesContinued) {
    const MeshTopology t = grid(6, 5);
    const auto prev = plane(t);
    const auto truth = moved(prev, Eigen::Matrix3d::Identity(), {3, -2, 1});
    std::vector<uint8_t> known(t.vertex_count(), 1);
    const size_t c = size_t(index_of(t, 5, 2));  // on the border: every source is on one side
    known[c] = 0;
    std::vector<cv::Point3f> stale_prev = prev;
    stale_prev[c] += cv::Point3f(150, 120, -40);  // where it was long ago
    const std::vector<uint8_t> prev_known(t.vertex_count(), 1);
    for (FillMethod m : {FillMethod::atd, FillMethod::tti}) {
        std::vector<cv::Point3f> cur = truth;
        cur[c] = {};
        std::vector<uint8_t> filled;
        auto n = fill_holes(t, m, stale_prev, prev_known, cur, known, filled);
        ASSERT_TRUE(n.ok());
        EXPECT_EQ(*n, 1u);
        // A plane: the continued line is exact.
        EXPECT_LT(cv::norm(cur[c] - truth[c]), 1e-3) << fill_method_name(m);
        // An offset of a square (a fresh t-1 position) is still carried as before.
        std::vector<cv::Point3f> fresh = prev;
        fresh[c] += cv::Point3f(4, 0, 0);
        cur[c] = {};
        ASSERT_TRUE(fill_holes(t, m, fresh, prev_known, cur, known, filled).ok());
        EXPECT_LT(cv::norm(cur[c] - (truth[c] + cv::Point3f(4, 0, 0))), 1e-3)
            << fill_method_name(m);
    }
}

TEST(HoleFilling, UnreachableVerticesStayUnfilled) {
    // Two separate patches of lattice; the second hidden whole: nothing to interpolate from.
    std::vector<cv::Point2i> uv;
    for (int u = 0; u < 4; ++u)
        for (int v = 0; v < 4; ++v) {
            uv.emplace_back(u, v);
            uv.emplace_back(u + 10, v);
        }
    const MeshTopology t = MeshTopology::from_grid(uv);
    const auto prev = plane(t);
    std::vector<uint8_t> known(t.vertex_count(), 1);
    for (size_t i = 0; i < t.vertex_count(); ++i)
        if (t.grid_uv[i].x >= 10 || t.grid_uv[i] == cv::Point2i(1, 1))
            known[i] = 0;
    for (FillMethod m : kMethods) {
        std::vector<cv::Point3f> cur = prev;
        const cv::Point3f marker(7, 7, 7);
        for (size_t i = 0; i < t.vertex_count(); ++i)
            if (!known[i])
                cur[i] = marker;
        std::vector<uint8_t> filled;
        auto n =
            fill_holes(t, m, prev, std::vector<uint8_t>(t.vertex_count(), 1), cur, known, filled);
        ASSERT_TRUE(n.ok());
        EXPECT_EQ(*n, 1u) << fill_method_name(m);
        for (size_t i = 0; i < t.vertex_count(); ++i) {
            if (t.grid_uv[i].x >= 10) {
                EXPECT_EQ(filled[i], 0);
                EXPECT_EQ(cur[i], marker);
            }
        }
    }
}

TEST(HoleFilling, RejectsBadInput) {
    const MeshTopology t = grid(4, 4);
    auto p = plane(t);
    std::vector<uint8_t> k(t.vertex_count(), 1), filled;
    std::vector<cv::Point3f> shorter(p.begin(), p.end() - 1);
    auto a = fill_holes(t, FillMethod::si, shorter, k, p, k, filled);
    ASSERT_FALSE(a.ok());
    EXPECT_EQ(a.error().code, Errc::invalid_argument);
    EXPECT_NE(a.error().message.find("prev_mm"), std::string::npos) << a.error().message;
    std::vector<uint8_t> k_short(t.vertex_count() - 2, 1);
    auto b = fill_holes(t, FillMethod::tti, p, k, p, k_short, filled);
    ASSERT_FALSE(b.ok());
    EXPECT_NE(b.error().message.find("cur_known"), std::string::npos) << b.error().message;
    MeshTopology broken = t;
    broken.neighbours[3][1] = 99;
    auto c = fill_holes(broken, FillMethod::atd, p, k, p, k, filled);
    ASSERT_FALSE(c.ok());
    EXPECT_NE(c.error().message.find("99"), std::string::npos) << c.error().message;
}

TEST(HoleFilling, WorkspaceReuseGivesTheSameResult) {
    const MeshTopology t = grid(9, 8);
    const auto prev = cylinder(t);
    const Eigen::Matrix3d r = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const auto truth = moved(prev, r, {1, 0, 0});
    const auto known = known_except(t, 1, 1, 3, 2, 6, 6);
    const std::vector<uint8_t> prev_known(t.vertex_count(), 1);
    HoleFiller filler;
    for (FillMethod m : kMethods) {
        std::vector<cv::Point3f> a = truth, b = truth;
        std::vector<uint8_t> fa, fb;
        ASSERT_TRUE(filler.fill(t, m, prev, prev_known, a, known, fa).ok());
        ASSERT_TRUE(filler.fill(t, m, prev, prev_known, a, known, fa).ok());  // again, reused
        ASSERT_TRUE(fill_holes(t, m, prev, prev_known, b, known, fb).ok());
        EXPECT_EQ(a, b) << fill_method_name(m);
        EXPECT_EQ(fa, fb);
    }
}

TEST(HoleFilling, WarmWorkspaceAllocatesNothing) {
    const MeshTopology t = grid(30, 27);  // ~800 vertices, 3 holes, one of them 6 rings deep
    const auto prev = cylinder(t);
    const Eigen::Matrix3d r = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const auto truth = moved(prev, r, {1, 0, 0});
    std::vector<uint8_t> known(t.vertex_count(), 1), filled;
    for (size_t i = 0; i < t.vertex_count(); ++i) {
        const cv::Point2i g = t.grid_uv[i];
        if ((g.x >= 3 && g.x < 15 && g.y >= 4 && g.y < 16) || g.x == 20 || g == cv::Point2i(25, 3))
            known[i] = 0;
    }
    const std::vector<uint8_t> prev_known(t.vertex_count(), 1);
    HoleFiller filler;
    std::vector<cv::Point3f> pos = truth;
    for (FillMethod m : kMethods)  // warm-up
        ASSERT_TRUE(filler.fill(t, m, prev, prev_known, pos, known, filled).ok());
    const uint64_t before = g_allocations.load();
    for (FillMethod m : kMethods) {
        auto n = filler.fill(t, m, prev, prev_known, pos, known, filled);
        ASSERT_TRUE(n.ok());
        EXPECT_GT(*n, 170u);
    }
    EXPECT_EQ(g_allocations.load(), before);
    // The counter counts: a fresh workspace allocates.
    ASSERT_TRUE(fill_holes(t, FillMethod::si, prev, prev_known, pos, known, filled).ok());
    EXPECT_GT(g_allocations.load(), before);
}

// --- One tracked simulated scenario, measured the paper's way ---------------------------------

uint64_t splitmix(uint64_t& s) {
    uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

TEST(HoleFilling, TrackedFlexionErrorsStayLow) {
    SceneConfig cfg;
    cfg.scenario = Scenario::flexion;
    cfg.seed = 3;
    auto scene = SuitScene::create(cfg);
    ASSERT_TRUE(scene.ok());
    // From 0.67 s (the elbow bending fastest), the rest model taken there: 21 frames.
    const int64_t t0 = 40 * 1'000'000'000LL / 60;
    cv::Mat left, right;
    scene->render(0, t0, 0, left);
    scene->render(1, t0, 0, right);
    auto rest = rest_model_from_images(left, right, scene->calibration(), scene->fabric().square_mm,
                                       {}, {});
    ASSERT_TRUE(rest.ok()) << rest.error().message;
    auto tracker = Tracker::create(*rest, scene->calibration(), {});
    ASSERT_TRUE(tracker.ok());
    MeshFrame prev, cur;
    HoleFiller filler;
    double sum[kFillMethodCount] = {}, sum2[kFillMethodCount] = {};
    size_t count = 0;
    uint64_t rng = 11;
    for (int f = 0; f <= 20; ++f) {
        const int64_t t = t0 + int64_t(f) * 1'000'000'000LL / 60;
        if (f > 0) {
            scene->render(0, t, uint64_t(f), left);
            scene->render(1, t, uint64_t(f), right);
        }
        ASSERT_TRUE((*tracker)->track(left, right, uint64_t(f), t, cur).ok());
        if (f >= 1) {
            const MeshTopology& topo = *cur.topology;
            const size_t n = topo.vertex_count();
            std::vector<uint8_t> prev_known(n, 0), known(n, 0), hidden(n, 0), filled;
            std::vector<cv::Point3f> prev_mm(n);
            for (size_t i = 0; i < n; ++i) {
                known[i] = cur.state[i] == VertexState::triangulated;
                if (i < prev.pos_mm.size()) {
                    prev_mm[i] = prev.pos_mm[i];
                    prev_known[i] = prev.state[i] == VertexState::triangulated;
                }
            }
            // Hide single vertices and 2x2 blocks, all triangulated at t and t-1, apart.
            for (int tries = 0; tries < 40; ++tries) {
                const size_t c = size_t(splitmix(rng) % n);
                const bool block = splitmix(rng) % 2;
                std::vector<int64_t> patch{int64_t(c)};
                if (block) {  // c, +u, +v, +u+v
                    const int32_t a = topo.neighbours[c][0];
                    patch = {int64_t(c), a, topo.neighbours[c][1],
                             a >= 0 ? topo.neighbours[size_t(a)][1] : -1};
                }
                // Holes inside the lattice (paper 6.4): every vertex of the patch has its four
                // neighbours. The lattice reaches grazing angles now, whose border corners are the
                // least precise, and a hole there is an extrapolation, not a fill.
                bool ok = true;
                for (int64_t i : patch) {
                    ok = ok && i >= 0 && known[size_t(i)] && prev_known[size_t(i)] &&
                         !hidden[size_t(i)];
                    for (int32_t j : topo.neighbours[size_t(std::max<int64_t>(i, 0))])
                        ok = ok && j >= 0;
                    if (!ok)
                        break;
                    for (int32_t j : topo.neighbours[size_t(i)])
                        ok = ok && (j < 0 || !hidden[size_t(j)]);
                }
                if (!ok)
                    continue;
                for (int64_t i : patch)
                    hidden[size_t(i)] = 1, known[size_t(i)] = 0;
            }
            for (int m = 0; m < kFillMethodCount; ++m) {
                std::vector<cv::Point3f> pos = cur.pos_mm;
                ASSERT_TRUE(
                    filler.fill(topo, FillMethod(m), prev_mm, prev_known, pos, known, filled).ok());
                for (size_t i = 0; i < n; ++i) {
                    if (!hidden[i])
                        continue;
                    ASSERT_TRUE(filled[i]);
                    const double e = cv::norm(pos[i] - cur.pos_mm[i]);
                    sum[m] += e;
                    sum2[m] += e * e;
                    count += m == 0;
                }
            }
        }
        std::swap(prev, cur);
    }
    ASSERT_GT(count, 200u);
    double mean[kFillMethodCount];
    for (int m = 0; m < kFillMethodCount; ++m) {
        mean[m] = sum[m] / double(count);
        const double sd = std::sqrt(std::max(0.0, sum2[m] / double(count) - mean[m] * mean[m]));
        std::printf("flexion %s: %zu hidden vertex-frames, error mean %.3f sd %.3f mm\n",
                    fill_method_name(FillMethod(m)), count, mean[m], sd);
    }
    // Bounds just above what this code measures on holes inside the lattice (si 1.15, atd 0.048,
    // tti 0.048 mm), so a regression fails.
    EXPECT_LT(mean[int(FillMethod::si)], 1.4);
    EXPECT_LT(mean[int(FillMethod::atd)], 0.06);
    EXPECT_LT(mean[int(FillMethod::tti)], 0.06);
}

}  // namespace
}  // namespace skincap::core
