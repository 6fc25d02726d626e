// SPDX-License-Identifier: Apache-2.0
// The benchmarks' input: full-size stereo pairs of the simulated suit, rendered once (outside any
// timing) at 60 Hz from t0_ns. A scene that cannot be made ends the benchmark program.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/sim/scene.hpp"

namespace skincap::bench {

struct RenderedFrames {
    core::StereoCalibration calib;
    core::FabricInfo fabric;
    std::vector<cv::Mat> left, right;
};

inline RenderedFrames render_frames(const core::SceneConfig& config, int frames,
                                    int64_t t0_ns = 1'000'000'000LL) {
    auto scene = core::SuitScene::create(config);
    if (!scene) {
        std::fprintf(stderr, "scene: %s\n", scene.error().message.c_str());
        std::exit(1);
    }
    RenderedFrames out;
    out.calib = scene->calibration();
    out.fabric = scene->fabric();
    for (int f = 0; f < frames; ++f) {
        const int64_t t = t0_ns + int64_t(f) * 1'000'000'000LL / 60;
        cv::Mat l, r;
        scene->render(0, t, uint64_t(f), l);
        scene->render(1, t, uint64_t(f), r);
        out.left.push_back(l);
        out.right.push_back(r);
    }
    return out;
}

}  // namespace skincap::bench
