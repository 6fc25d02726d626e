// SPDX-License-Identifier: Apache-2.0
// X-corner detector at the camera's resolution (1456x1088) on a seeded synthetic checker with
// ~800 corners (refinement at ring radius 3 and 5 side by side), next to OpenCV's corner detectors
// on the same image in the same run. OpenCV runs single-threaded (cv::setNumThreads(1)), like our
// detector.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "skincap/core/track/xcorner.hpp"

namespace {

using skincap::core::XCorner;
using skincap::core::XCornerFix;
using skincap::core::XCornerParams;

uint64_t splitmix64(uint64_t& s) {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

struct Scene {
    cv::Mat gray;
    std::vector<cv::Point2f> truth;      // interior corners
    std::vector<cv::Point2f> predicted;  // truth moved by up to +-1.5 px
};

// Board of 44 px squares, rolled 8 deg and tilted 20 deg, supersampled 8x8 at edges, blurred
// (sigma 0.8) and noisy (sigma 2): ~800 corners.
const Scene& scene() {
    static const Scene s = [] {
        Scene sc;
        const cv::Size size(1456, 1088);
        const int nx = 40, ny = 31;
        const double sq = 44, f = 1500, r = 8 * CV_PI / 180, t = 20 * CV_PI / 180;
        const cv::Matx33d Rz(std::cos(r), -std::sin(r), 0, std::sin(r), std::cos(r), 0, 0, 0, 1);
        const cv::Matx33d Ry(std::cos(t), 0, std::sin(t), 0, 1, 0, -std::sin(t), 0, std::cos(t));
        const cv::Matx33d R = Ry * Rz;
        const cv::Matx33d K(f, 0, size.width / 2.0, 0, f, size.height / 2.0, 0, 0, 1);
        const cv::Matx33d P(R(0, 0), R(0, 1), 0, R(1, 0), R(1, 1), 0, R(2, 0), R(2, 1), f);
        const cv::Matx33d S(sq, 0, -sq * nx / 2.0, 0, sq, -sq * ny / 2.0, 0, 0, 1);
        const cv::Matx33d H = K * P * S;
        const cv::Matx33d Hi = H.inv();
        auto shade = [&](double x, double y) {
            const cv::Vec3d b = Hi * cv::Vec3d(x, y, 1);
            const double u = b[0] / b[2], v = b[1] / b[2];
            if (u < 0 || v < 0 || u >= nx || v >= ny)
                return 200.0;
            return ((static_cast<int>(u) + static_cast<int>(v)) & 1) ? 40.0 : 210.0;
        };
        cv::Mat img(size, CV_64F);
        for (int y = 0; y < size.height; ++y)
            for (int x = 0; x < size.width; ++x) {
                const double a = shade(x - 0.5, y - 0.5);
                if (a == shade(x + 0.5, y - 0.5) && a == shade(x - 0.5, y + 0.5) &&
                    a == shade(x + 0.5, y + 0.5)) {
                    img.at<double>(y, x) = a;
                    continue;
                }
                double acc = 0;
                for (int j = 0; j < 8; ++j)
                    for (int i = 0; i < 8; ++i)
                        acc += shade(x - 0.5 + (i + 0.5) / 8, y - 0.5 + (j + 0.5) / 8);
                img.at<double>(y, x) = acc / 64;
            }
        cv::GaussianBlur(img, img, cv::Size(0, 0), 0.8);
        cv::Mat noise(size, CV_64F);
        cv::RNG rng(42);
        rng.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
        img += noise;
        img.convertTo(sc.gray, CV_8U);
        uint64_t seed = 7;
        for (int j = 1; j < ny; ++j)
            for (int i = 1; i < nx; ++i) {
                const cv::Vec3d p = H * cv::Vec3d(i, j, 1);
                const cv::Point2f q(static_cast<float>(p[0] / p[2]),
                                    static_cast<float>(p[1] / p[2]));
                if (q.x < 16 || q.y < 16 || q.x > size.width - 17 || q.y > size.height - 17)
                    continue;
                sc.truth.push_back(q);
                const float dx = static_cast<float>(splitmix64(seed) % 25) / 8.f - 1.5f;
                const float dy = static_cast<float>(splitmix64(seed) % 25) / 8.f - 1.5f;
                sc.predicted.emplace_back(q.x + dx, q.y + dy);
            }
        return sc;
    }();
    return s;
}

void BM_DetectXCorners(benchmark::State& state) {
    const Scene& sc = scene();
    XCornerParams p;
    skincap::core::XCornerWorkspace ws;
    std::vector<XCorner> out;
    for (auto _ : state) {
        if (!skincap::core::detect_xcorners(sc.gray, p, out, ws).ok())
            state.SkipWithError("detect failed");
        benchmark::DoNotOptimize(out.data());
    }
    state.counters["corners"] = static_cast<double>(out.size());
    state.counters["truth"] = static_cast<double>(sc.truth.size());
}
BENCHMARK(BM_DetectXCorners)->Unit(benchmark::kMillisecond);

void BM_XCornerResponseMap(benchmark::State& state) {  // the dense response alone
    const Scene& sc = scene();
    cv::Mat r;
    for (auto _ : state) {
        if (!skincap::core::xcorner_response_map(sc.gray, 5, r).ok())
            state.SkipWithError("response failed");
        benchmark::DoNotOptimize(r.data);
    }
}
BENCHMARK(BM_XCornerResponseMap)->Unit(benchmark::kMillisecond);

void BM_RefineXCorners(benchmark::State& state) {
    const Scene& sc = scene();
    const int search = static_cast<int>(state.range(0));
    std::vector<XCornerFix> out;
    for (auto _ : state) {
        if (!skincap::core::refine_xcorners(sc.gray, sc.predicted, search, out).ok())
            state.SkipWithError("refine failed");
        benchmark::DoNotOptimize(out.data());
    }
    int found = 0;
    for (const XCornerFix& f : out)
        found += f.found ? 1 : 0;
    state.counters["predictions"] = static_cast<double>(sc.predicted.size());
    state.counters["found"] = found;
}
BENCHMARK(BM_RefineXCorners)->Arg(2)->Arg(3)->Unit(benchmark::kMicrosecond);

// refine_xcorners at ring radius 3 (xcorner_params_for_ring_radius(3): refine radius 3) and 5 (the
// defaults, refine radius 4) on the same predictions, search +-2 px, both timed in every iteration
// so that the ratio comes from the same run (and the same machine load).
void BM_RefineXCorners_Ring3vs5(benchmark::State& state) {
    const Scene& sc = scene();
    const XCornerParams p3 = skincap::core::xcorner_params_for_ring_radius(3);
    const XCornerParams p5;
    std::vector<XCornerFix> out3, out5;
    double t3 = 0, t5 = 0;
    for (auto _ : state) {
        const auto a = std::chrono::steady_clock::now();
        if (!skincap::core::refine_xcorners(sc.gray, sc.predicted, 2, out3, p3).ok())
            state.SkipWithError("refine failed");
        const auto b = std::chrono::steady_clock::now();
        if (!skincap::core::refine_xcorners(sc.gray, sc.predicted, 2, out5, p5).ok())
            state.SkipWithError("refine failed");
        const auto c = std::chrono::steady_clock::now();
        benchmark::DoNotOptimize(out3.data());
        benchmark::DoNotOptimize(out5.data());
        t3 += std::chrono::duration<double, std::micro>(b - a).count();
        t5 += std::chrono::duration<double, std::micro>(c - b).count();
    }
    int found3 = 0, found5 = 0;
    for (const XCornerFix& f : out3)
        found3 += f.found ? 1 : 0;
    for (const XCornerFix& f : out5)
        found5 += f.found ? 1 : 0;
    const double n = static_cast<double>(state.iterations());
    state.counters["predictions"] = static_cast<double>(sc.predicted.size());
    state.counters["found_r3"] = found3;
    state.counters["found_r5"] = found5;
    state.counters["r3_us"] = t3 / n;
    state.counters["r5_us"] = t5 / n;
    state.counters["r3_over_r5"] = t5 > 0 ? t3 / t5 : 0;
}
BENCHMARK(BM_RefineXCorners_Ring3vs5)->Unit(benchmark::kMicrosecond);

void BM_OpenCV_goodFeaturesToTrack(benchmark::State& state) {
    cv::setNumThreads(1);
    const Scene& sc = scene();
    std::vector<cv::Point2f> corners;
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
    for (auto _ : state) {
        cv::goodFeaturesToTrack(sc.gray, corners, 1000, 0.01, 10);
        cv::cornerSubPix(sc.gray, corners, cv::Size(5, 5), cv::Size(-1, -1), crit);
        benchmark::DoNotOptimize(corners.data());
    }
    state.counters["corners"] = static_cast<double>(corners.size());
}
BENCHMARK(BM_OpenCV_goodFeaturesToTrack)->Unit(benchmark::kMillisecond);

void BM_OpenCV_cornerHarris(benchmark::State& state) {
    cv::setNumThreads(1);
    const Scene& sc = scene();
    cv::Mat dst;
    for (auto _ : state) {
        cv::cornerHarris(sc.gray, dst, 2, 3, 0.04);
        benchmark::DoNotOptimize(dst.data);
    }
}
BENCHMARK(BM_OpenCV_cornerHarris)->Unit(benchmark::kMillisecond);

// cornerSubPix alone on the same predictions as BM_RefineXCorners.
void BM_OpenCV_cornerSubPix(benchmark::State& state) {
    cv::setNumThreads(1);
    const Scene& sc = scene();
    std::vector<cv::Point2f> corners;
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
    for (auto _ : state) {
        corners = sc.predicted;
        cv::cornerSubPix(sc.gray, corners, cv::Size(5, 5), cv::Size(-1, -1), crit);
        benchmark::DoNotOptimize(corners.data());
    }
}
BENCHMARK(BM_OpenCV_cornerSubPix)->Unit(benchmark::kMicrosecond);

}  // namespace
