// SPDX-License-Identifier: Apache-2.0
// The per-frame core step (paper 5.2 to 6.2: predict, refine on the X-corners, triangulate,
// validate) on both views of 1456x1088, next to a plain OpenCV pipeline on the same frames
// (goodFeaturesToTrack once; per frame calcOpticalFlowPyrLK 21x21, 3 levels, cornerSubPix,
// triangulatePoints). One thread. The fabric has 5.8 mm squares so that about 800 corners fill the
// view.
//   build/host/bench/bench_tracker
//   taskset -c 1 build/host/bench/bench_tracker --benchmark_filter='CoreTrackStereoFrame$|OpenCV'
//       (pinned to one core: two binaries compared in turns on a small VM vary far less)
//   valgrind --tool=callgrind --toggle-collect='skincap::core::Tracker::track*'
//       build/host/bench/bench_tracker --benchmark_filter='CoreTrackStereoFrame/iterations'
//   valgrind --tool=callgrind --toggle-collect='*BM_OpenCVPipeline*'
//       build/host/bench/bench_tracker --benchmark_filter='OpenCVPipeline/iterations'
// (instructions per frame: the collected Ir divided by the 24 frames of the pass; the OpenCV
// figure includes its one-off pairing of goodFeaturesToTrack's features, small next to 24 frames)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "../../rendered_frames.hpp"
#include "skincap/core/sim/scene.hpp"
#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/tracker.hpp"

namespace {

using namespace skincap::core;

constexpr int kFrames = 24;

struct Data {
    StereoCalibration calib;
    std::vector<cv::Mat> left, right;
    RestModel rest;
    // The same frames with a card in front of both cameras over 30 % of the corners (frames 1 on;
    // frame 0 is the rest pose).
    std::vector<cv::Mat> left_occ, right_occ;
};

const Data& data() {
    static const std::unique_ptr<Data> d = [] {
        cv::setNumThreads(1);  // one thread for both pipelines: the comparison is per core
        SceneConfig cfg;
        cfg.scenario = Scenario::bulge;
        cfg.square_mm = 5.8;
        cfg.seed = 1;
        // A bulge from its fastest phase (t = 1 s on): real motion from frame to frame.
        auto r = skincap::bench::render_frames(cfg, kFrames);
        auto out = std::make_unique<Data>();
        out->calib = r.calib;
        out->left = std::move(r.left);
        out->right = std::move(r.right);
        auto rest =
            rest_model_from_images(out->left[0], out->right[0], out->calib, cfg.square_mm, {}, {});
        if (!rest) {
            std::fprintf(stderr, "rest model: %s\n", rest.error().message.c_str());
            std::exit(1);
        }
        out->rest = std::move(*rest);
        // The card: a band across the middle 30 % of the corners, by their x in each view.
        std::vector<cv::Mat>* occ[2] = {&out->left_occ, &out->right_occ};
        const std::vector<cv::Mat>* src[2] = {&out->left, &out->right};
        for (int v = 0; v < 2; ++v) {
            std::vector<float> xs;
            for (const auto& p : out->rest.rest_px[size_t(v)])
                xs.push_back(p.x);
            std::sort(xs.begin(), xs.end());
            const int x0 = int(xs[size_t(0.35 * double(xs.size()))]);
            const int x1 = int(xs[size_t(0.65 * double(xs.size()))]);
            for (int f = 0; f < kFrames; ++f) {
                cv::Mat m = (*src[v])[size_t(f)].clone();
                if (f > 0)
                    m(cv::Rect(x0, 0, x1 - x0, m.rows)).setTo(cv::Scalar(128));
                occ[v]->push_back(m);
            }
        }
        return out;
    }();
    return *d;
}

// The tracker's own stage times (Tracker::track's stage_ns), so that a change in the per-frame
// cost can be traced to its stage: counters refine_ms ... extend_ms, mean per frame (refine_ms
// includes the prediction; what follows the extension, keeping the images, grading the precision
// and the report, is the rest of the frame's time).
class SteadyClock : public StageClock {
  public:
    int64_t now_ns() override {
        return std::chrono::duration_cast<std::chrono::nanoseconds>(
                   std::chrono::steady_clock::now().time_since_epoch())
            .count();
    }
};

void track_frames(benchmark::State& state, const std::vector<cv::Mat>& left,
                  const std::vector<cv::Mat>& right, const TrackerParams& prm = {}) {
    const Data& d = data();
    std::unique_ptr<Tracker> tracker;
    MeshFrame mesh;
    SteadyClock clock;
    std::array<int64_t, kTrackStages> stage_ns{}, stage_sum_ns{};
    int f = 0;
    uint64_t state0 = 0, estimated = 0, frames = 0;
    for (auto _ : state) {
        if (f == 0) {
            state.PauseTiming();
            auto created = Tracker::create(d.rest, d.calib, prm);
            tracker = std::move(created.value());
            state.ResumeTiming();
        }
        if (!tracker->track(left[size_t(f)], right[size_t(f)], uint64_t(f), 0, mesh, &clock,
                            &stage_ns))
            state.SkipWithError("track");
        for (int s = 0; s < kTrackStages; ++s)
            stage_sum_ns[size_t(s)] += stage_ns[size_t(s)];
        state0 += mesh.report.state_counts[0];
        estimated += mesh.report.state_counts[1] + mesh.report.state_counts[2];
        ++frames;
        f = (f + 1) % kFrames;
    }
    state.counters["corners"] = double(d.rest.topology->vertex_count());
    state.counters["state0_per_frame"] = double(state0) / double(frames);
    state.counters["state12_per_frame"] = double(estimated) / double(frames);
    for (int s = 0; s < kTrackStages; ++s)
        state.counters[std::string(track_stage_name(TrackStage(s))) + "_ms"] =
            double(stage_sum_ns[size_t(s)]) * 1e-6 / double(frames);
}

void BM_CoreTrackStereoFrame(benchmark::State& state) {
    track_frames(state, data().left, data().right);
}
BENCHMARK(BM_CoreTrackStereoFrame)->Unit(benchmark::kMillisecond);
// One pass over the take (rest frame included), for callgrind: instructions per frame = Ir / 24.
BENCHMARK(BM_CoreTrackStereoFrame)->Unit(benchmark::kMillisecond)->Iterations(kFrames);

// A card over 30 % of the corners in both views (Core II: one-view estimates, hole filling and
// re-acquisition attempts every frame).
void BM_CoreTrackStereoFrameOccluded30(benchmark::State& state) {
    track_frames(state, data().left_occ, data().right_occ);
}
BENCHMARK(BM_CoreTrackStereoFrameOccluded30)->Unit(benchmark::kMillisecond);

// The two above with the search adapted to the foreshortening (TrackerParams::affine_search, off
// by default): what it costs where it finds little (a board facing the cameras) and where an
// occluder hides corners it must not look for at length.
TrackerParams affine_on() {
    TrackerParams p;
    p.affine_search = true;
    return p;
}
void BM_CoreTrackStereoFrameAffine(benchmark::State& state) {
    track_frames(state, data().left, data().right, affine_on());
}
BENCHMARK(BM_CoreTrackStereoFrameAffine)->Unit(benchmark::kMillisecond);
void BM_CoreTrackStereoFrameOccluded30Affine(benchmark::State& state) {
    track_frames(state, data().left_occ, data().right_occ, affine_on());
}
BENCHMARK(BM_CoreTrackStereoFrameOccluded30Affine)->Unit(benchmark::kMillisecond);

// Without the precision grading (TrackerParams::state0_max_error_mm = 0): what grading each
// frame's corners costs, against the two lines above with it (the default).
TrackerParams grading_off() {
    TrackerParams p;
    p.state0_max_error_mm = 0;
    return p;
}
void BM_CoreTrackStereoFrameNoGrading(benchmark::State& state) {
    track_frames(state, data().left, data().right, grading_off());
}
BENCHMARK(BM_CoreTrackStereoFrameNoGrading)->Unit(benchmark::kMillisecond);
void BM_CoreTrackStereoFrameOccluded30NoGrading(benchmark::State& state) {
    track_frames(state, data().left_occ, data().right_occ, grading_off());
}
BENCHMARK(BM_CoreTrackStereoFrameOccluded30NoGrading)->Unit(benchmark::kMillisecond);

// The plain OpenCV pipeline, on the same frames and the same corners (features found once by
// goodFeaturesToTrack on frame 0, paired between the views through the rest model).
void BM_OpenCVPipeline(benchmark::State& state) {
    const Data& d = data();
    std::vector<cv::Point2f> init[2];
    {
        const cv::Mat* img[2] = {&d.left[0], &d.right[0]};
        for (int v = 0; v < 2; ++v) {
            std::vector<cv::Point2f> feats;
            cv::goodFeaturesToTrack(*img[v], feats, 2000, 0.01, 5);
            // Pair: the feature nearest to each rest vertex in this view.
            for (const cv::Point2f& p : d.rest.rest_px[size_t(v)]) {
                cv::Point2f best = p;
                double bd = 1e9;
                for (const auto& q : feats)
                    if (cv::norm(q - p) < bd)
                        bd = cv::norm(q - p), best = q;
                init[v].push_back(best);
            }
        }
    }
    const cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F);
    cv::Mat P2(3, 4, CV_64F);
    cv::Mat(d.calib.R).copyTo(P2(cv::Rect(0, 0, 3, 3)));
    cv::Mat(d.calib.T_mm).copyTo(P2(cv::Rect(3, 0, 1, 3)));
    std::vector<cv::Point2f> pts[2], next[2], und[2];
    std::vector<uchar> status;
    std::vector<float> err;
    cv::Mat X;
    int f = 0;
    const cv::TermCriteria sub(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
    for (auto _ : state) {
        if (f == 0) {
            pts[0] = init[0];
            pts[1] = init[1];
            f = 1;
        }
        const cv::Mat* prev[2] = {&d.left[size_t(f - 1)], &d.right[size_t(f - 1)]};
        const cv::Mat* cur[2] = {&d.left[size_t(f)], &d.right[size_t(f)]};
        for (int v = 0; v < 2; ++v) {
            cv::calcOpticalFlowPyrLK(*prev[v], *cur[v], pts[v], next[v], status, err,
                                     cv::Size(21, 21), 3);
            cv::cornerSubPix(*cur[v], next[v], cv::Size(5, 5), cv::Size(-1, -1), sub);
            cv::undistortPoints(next[v], und[v], cv::Mat(d.calib.intrinsics(v)),
                                d.calib.distortion(v));
            pts[v].swap(next[v]);
        }
        cv::triangulatePoints(P1, P2, und[0], und[1], X);
        benchmark::DoNotOptimize(X.data);
        f = (f + 1) % kFrames;
    }
    state.counters["corners"] = double(init[0].size());
}
BENCHMARK(BM_OpenCVPipeline)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenCVPipeline)->Unit(benchmark::kMillisecond)->Iterations(kFrames);

}  // namespace
