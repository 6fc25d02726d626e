// SPDX-License-Identifier: Apache-2.0
// One-view occluded points (paper 6.3): solve_one_view() on patches of 1, 10 and 30 one-view
// corners of a 20 mm grid on a cylinder (radius 60 mm, 1 m away), stretched 2 % and moved between
// the two frames, with 4-neighbour edges (diag = 0) or the quads' diagonals too (diag = 1); and
// rays_of() for 30 pixels. One thread.
//   build/host/bench/bench_one_view --benchmark_min_time=0.5
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "../../../tests/core/track/test_rig.hpp"
#include "skincap/core/track/one_view.hpp"

namespace {

using namespace skincap::core;

constexpr int kCols = 7, kRows = 9;
int idx(int c, int r) {
    return r * kCols + c;
}

std::vector<cv::Point3d> grid(double stretch, double angle, cv::Point3d shift) {
    const double radius = 60, square = 20 * stretch;
    std::vector<cv::Point3d> out(kCols * kRows);
    for (int r = 0; r < kRows; ++r)
        for (int c = 0; c < kCols; ++c) {
            const double th = (c - kCols / 2) * square / radius + angle;
            out[idx(c, r)] = cv::Point3d(75 + radius * std::sin(th), (r - kRows / 2) * square,
                                         1000 + radius - radius * std::cos(th)) +
                             shift;
        }
    return out;
}

OneViewProblem problem(int unknowns, bool diagonals) {
    // A w x h patch inside the grid's border: 1 = 1x1, 10 = 5x2, 30 = 5x6.
    const int w = unknowns == 1 ? 1 : 5, h = unknowns / w;
    const StereoCalibration calib = skincap::test::test_rig();
    const auto prev = grid(1.0, 0, {}), cur = grid(1.02, 0.02, {2, -1, 3});
    OneViewProblem p;
    std::vector<int> unknown_of(prev.size(), -1), fixed_of(prev.size(), -1);
    std::vector<cv::Point2f> px;
    std::vector<int> hidden;
    for (int r = 1; r <= h; ++r)
        for (int c = 1; c <= w; ++c) {
            unknown_of[idx(c, r)] = static_cast<int>(hidden.size());
            hidden.push_back(idx(c, r));
            std::vector<cv::Point2d> out;
            project_points(calib, 0, {cur[idx(c, r)]}, out);
            px.emplace_back(static_cast<float>(out[0].x), static_cast<float>(out[0].y));
        }
    auto rays = rays_of(calib, 0, px);
    for (size_t i = 0; i < hidden.size(); ++i)
        p.unknowns.push_back({(*rays)[i], depth_along((*rays)[i], prev[hidden[i]])});
    auto add = [&](int v, int u) {
        if (unknown_of[v] < 0)
            std::swap(v, u);
        if (unknown_of[v] < 0)
            return;
        const double len = cv::norm(prev[v] - prev[u]);
        if (unknown_of[u] >= 0) {
            p.edges.push_back({unknown_of[v], unknown_of[u], false, len});
            return;
        }
        if (fixed_of[u] < 0) {
            fixed_of[u] = static_cast<int>(p.fixed_mm.size());
            p.fixed_mm.push_back(cur[u]);
        }
        p.edges.push_back({unknown_of[v], fixed_of[u], true, len});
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
    return p;
}

void BM_SolveOneView(benchmark::State& state) {
    const OneViewProblem p = problem(static_cast<int>(state.range(0)), state.range(1) != 0);
    int iterations = 0;
    for (auto _ : state) {
        auto s = solve_one_view(p);
        benchmark::DoNotOptimize(s);
        iterations = s->iterations;
    }
    state.counters["newton_iters"] = iterations;
    state.counters["edges"] = static_cast<double>(p.edges.size());
}
BENCHMARK(BM_SolveOneView)
    ->ArgNames({"unknowns", "diag"})
    ->Args({1, 0})
    ->Args({10, 0})
    ->Args({30, 0})
    ->Args({1, 1})
    ->Args({10, 1})
    ->Args({30, 1})
    ->Unit(benchmark::kMicrosecond);

void BM_RaysOf30(benchmark::State& state) {
    cv::setNumThreads(1);
    const StereoCalibration calib = skincap::test::test_rig();
    std::vector<cv::Point2f> px;
    for (int i = 0; i < 30; ++i)
        px.emplace_back(600.0f + 7.0f * static_cast<float>(i),
                        500.0f + 3.0f * static_cast<float>(i));
    for (auto _ : state) {
        auto r = rays_of(calib, 1, px);
        benchmark::DoNotOptimize(r);
    }
}
BENCHMARK(BM_RaysOf30)->Unit(benchmark::kMicrosecond);

}  // namespace
