// SPDX-License-Identifier: Apache-2.0
// The simulated scene's renderer: stereo pairs per second at the IMX296's 1456x1088, with the
// photometric effects on (blur and noise), against a baseline in the same binary: the photometric
// post-processing alone (the same cv::GaussianBlur, cv::RNG normal fill and saturating add over two
// images), so the figure reads as "rendering costs N times the post-processing".
//
// OpenCV runs single-threaded here (cv::setNumThreads(1)): the renderer itself is single-threaded
// and the target (>= 15 pairs/s) is for one core.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "skincap/core/sim/scene.hpp"

namespace {

using skincap::core::Scenario;
using skincap::core::SceneConfig;
using skincap::core::SuitScene;

constexpr int64_t kFrameNs = 16'666'667;  // 60 fps

// The scenario's scene, rendered on one thread; nullopt (the benchmark skipped) if it cannot be
// made.
std::optional<SuitScene> make_scene(benchmark::State& state, Scenario scenario) {
    cv::setNumThreads(1);
    SceneConfig config;
    config.scenario = scenario;
    auto scene = SuitScene::create(config);
    if (!scene) {
        state.SkipWithError(scene.error().message.c_str());
        return std::nullopt;
    }
    return std::move(*scene);
}

void BM_RenderStereoPair(benchmark::State& state, Scenario scenario) {
    auto scene = make_scene(state, scenario);
    if (!scene)
        return;
    cv::Mat left, right;
    uint64_t frame = 0;
    for (auto _ : state) {
        // Cycle through the first 6 s so every phase of the scenario is timed.
        const int64_t t_ns = static_cast<int64_t>(frame % 360) * kFrameNs;
        scene->render(0, t_ns, frame, left);
        scene->render(1, t_ns, frame, right);
        benchmark::DoNotOptimize(left.data);
        benchmark::DoNotOptimize(right.data);
        ++frame;
    }
    state.counters["pairs_per_s"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_GroundTruth(benchmark::State& state, Scenario scenario) {
    auto scene = make_scene(state, scenario);
    if (!scene)
        return;
    uint64_t frame = 0;
    for (auto _ : state) {
        auto gt = scene->ground_truth(static_cast<int64_t>(frame % 360) * kFrameNs);
        benchmark::DoNotOptimize(gt.data());
        ++frame;
    }
    state.counters["frames_per_s"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Baseline: the photometric post-processing of one pair without any rendering.
void BM_BaselineFill(benchmark::State& state) {
    cv::setNumThreads(1);
    const SceneConfig config;
    const cv::Size size = config.image_size;
    cv::Mat1f img(size, 120.0f), blurred, noise(size);
    cv::Mat out[2];
    uint64_t frame = 0;
    for (auto _ : state) {
        for (int view = 0; view < 2; ++view) {
            cv::GaussianBlur(img, blurred, cv::Size(0, 0), config.blur_sigma_px,
                             config.blur_sigma_px, cv::BORDER_REPLICATE);
            cv::RNG rng(frame * 2 + static_cast<uint64_t>(view) + 1);
            rng.fill(noise, cv::RNG::NORMAL, 0.0, config.noise_sigma);
            cv::add(blurred, noise, out[view], cv::noArray(), CV_8U);
            benchmark::DoNotOptimize(out[view].data);
        }
        ++frame;
    }
    state.counters["pairs_per_s"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_BaselineFill)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_RenderStereoPair, rest, Scenario::rest)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_RenderStereoPair, bulge, Scenario::bulge)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_RenderStereoPair, occlusion, Scenario::occlusion)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_RenderStereoPair, fast, Scenario::fast)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_RenderStereoPair, flexion, Scenario::flexion)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_GroundTruth, occlusion, Scenario::occlusion)->Unit(benchmark::kMillisecond);

}  // namespace
