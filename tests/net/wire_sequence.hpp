// SPDX-License-Identifier: Apache-2.0
// Simulated mesh sequences for the wire-format tests and benchmark: the suit scene's ground truth
// at 60 fps with the tracker's kind of noise, deterministic (seeded).
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "skincap/core/base/mesh.hpp"
#include "skincap/core/sim/scene.hpp"

namespace skincap::net::testing {

struct SimSequence {
    std::shared_ptr<const core::MeshTopology> topology;
    std::vector<core::MeshFrame> frames;
};

// The mesh: the `vertices` suit corners (checker square `square_mm`) nearest the middle of the suit
// (u-major order, as the scene lists them). States from visibility (both views: triangulated, one:
// one_view, none: interpolated); positions are the ground truth plus Gaussian noise of the
// tracker's order (0.05 mm triangulated, 0.2 mm one view, 0.5 mm interpolated;
// tests/core/test_tracker.cpp measures state-0 RMSE of that order), so the codec sees realistic
// high-frequency content.
inline SimSequence make_sequence(core::Scenario scenario, int frames, uint64_t seed,
                                 size_t vertices = 800, double square_mm = 5.0) {
    core::SceneConfig cfg;
    cfg.square_mm = square_mm;  // 800 corners visible at rest need a fine checker
    cfg.scenario = scenario;
    cfg.seed = seed;
    auto scene = core::SuitScene::create(cfg);
    SimSequence seq;
    if (!scene.ok())
        return seq;
    const auto gt0 = scene->ground_truth(0);
    // Keep the corners visible in both views at rest, then the first `vertices` of them.
    std::vector<size_t> keep;
    for (size_t i = 0; i < gt0.size(); ++i)
        if (gt0[i].vis_left && gt0[i].vis_right)
            keep.push_back(i);
    if (keep.size() > vertices) {
        const size_t start = (keep.size() - vertices) / 2;
        keep =
            std::vector<size_t>(keep.begin() + long(start), keep.begin() + long(start + vertices));
    }
    std::vector<cv::Point2i> uv;
    for (size_t i : keep)
        uv.emplace_back(gt0[i].u, gt0[i].v);
    seq.topology = std::make_shared<const core::MeshTopology>(core::MeshTopology::from_grid(uv));
    std::mt19937_64 rng(seed * 7919 + static_cast<uint64_t>(scenario));
    std::normal_distribution<double> noise(0.0, 1.0);
    for (int f = 0; f < frames; ++f) {
        const int64_t t = int64_t(f) * 1'000'000'000LL / 60;
        const auto gt = scene->ground_truth(t);
        core::MeshFrame m;
        m.frame_index = uint64_t(f);
        m.capture_ns = t;
        m.topology = seq.topology;
        m.pos_mm.resize(keep.size());
        m.state.resize(keep.size());
        for (size_t k = 0; k < keep.size(); ++k) {
            const auto& g = gt[keep[k]];
            const int views = int(g.vis_left) + int(g.vis_right);
            const double sigma = views == 2 ? 0.05 : views == 1 ? 0.2 : 0.5;
            m.state[k] = views == 2   ? core::VertexState::triangulated
                         : views == 1 ? core::VertexState::one_view
                                      : core::VertexState::interpolated;
            m.pos_mm[k] = cv::Point3f(float(g.pos_mm.x + sigma * noise(rng)),
                                      float(g.pos_mm.y + sigma * noise(rng)),
                                      float(g.pos_mm.z + sigma * noise(rng)));
        }
        m.update_report();
        seq.frames.push_back(std::move(m));
    }
    return seq;
}

}  // namespace skincap::net::testing
