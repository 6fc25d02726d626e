// SPDX-License-Identifier: Apache-2.0
// TakeWriter::write_frame of a rendered 1456x1088 stereo pair (the simulated suit, 8 frames of the
// bulge scenario in turn) in PGM against the baseline in the same binary, PNG at zlib level 1 (the
// take's default). The box records at 60 Hz: a pair has 16.7 ms, encoding and writing included.
// Counters: bytes_per_pair (both files), pairs_per_s, and MB_per_s_at_60Hz (what the disk must
// sustain at camera rate).
//   build/host/bench/bench_take_write --benchmark_min_time=0.5
// The take goes to a folder under the system temp dir (TMPDIR), restarted every 30 pairs outside
// the timing so the disk use stays bounded (~100 MB for PGM). The write lands in the page cache:
// the figure is the CPU cost of a frame, not the disk's sustained rate.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#include <opencv2/core.hpp>

#include "../../rendered_frames.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/core/sim/scene.hpp"

namespace {

namespace fs = std::filesystem;
using namespace skincap::core;

constexpr int kFrames = 8;              // rendered pairs, written in turn
constexpr uint64_t kPairsPerTake = 30;  // then a new take (untimed), to bound the disk use

struct Data {
    StereoCalibration calib;
    FabricInfo fabric;
    std::vector<cv::Mat> left, right;
};

const Data& data() {
    static const std::unique_ptr<Data> d = [] {
        cv::setNumThreads(1);  // the writer encodes on one thread
        SceneConfig cfg;
        cfg.scenario = Scenario::bulge;
        cfg.seed = 1;
        auto r = skincap::bench::render_frames(cfg, kFrames);
        auto out = std::make_unique<Data>();
        out->calib = r.calib;
        out->fabric = r.fabric;
        out->left = std::move(r.left);
        out->right = std::move(r.right);
        return out;
    }();
    return *d;
}

// Bytes of the frame files written so far in `partial` (left/ and right/).
uintmax_t frame_bytes(const fs::path& partial) {
    uintmax_t total = 0;
    std::error_code ec;
    for (const char* side : {"left", "right"}) {
        for (const auto& e : fs::directory_iterator(partial / side, ec))
            total += e.file_size(ec);
    }
    return total;
}

void BM_WriteFrame(benchmark::State& state, ImageFormat format) {
    const Data& d = data();
    const fs::path root =
        fs::temp_directory_path() / ("skincap_bench_take_write_" + std::to_string(::getpid()));
    std::error_code ec;
    fs::remove_all(root, ec);
    fs::create_directories(root, ec);
    TakeWriterOptions options;
    options.format = format;

    uint64_t takes = 0, pairs = 0;
    uintmax_t bytes = 0;
    std::unique_ptr<TakeWriter> writer;
    fs::path partial;
    const auto close_take = [&] {
        if (!writer)
            return;
        bytes += frame_bytes(partial);
        pairs += writer->frames_written();
        writer.reset();  // without finish(): DIR.partial stays, removed here
        fs::remove_all(partial, ec);
    };
    const auto open_take = [&]() -> bool {
        const fs::path dir = root / ("take" + std::to_string(takes++));
        partial = dir;
        partial += ".partial";
        auto w = TakeWriter::create(dir, d.calib, d.fabric, options);
        if (!w) {
            state.SkipWithError(w.error().message.c_str());
            return false;
        }
        writer = std::move(*w);
        return true;
    };
    if (!open_take())
        return;
    uint64_t i = 0;
    for (auto _ : state) {
        if (writer->frames_written() == kPairsPerTake) {
            state.PauseTiming();
            close_take();
            const bool ok = open_take();
            state.ResumeTiming();
            if (!ok)
                break;
        }
        PairMeta meta;
        meta.index = writer->frames_written();
        const size_t f = i++ % kFrames;
        if (skincap::Status s = writer->write_frame(meta, d.left[f], d.right[f]); !s) {
            state.SkipWithError(s.error().message.c_str());
            break;
        }
    }
    close_take();
    fs::remove_all(root, ec);
    const double per_pair = pairs ? static_cast<double>(bytes) / static_cast<double>(pairs) : 0.0;
    state.counters["bytes_per_pair"] = per_pair;
    state.counters["MB_per_s_at_60Hz"] = per_pair * 60.0 / 1e6;
    state.counters["pairs_per_s"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_WriteFrame, png_baseline, ImageFormat::png)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_WriteFrame, pgm, ImageFormat::pgm)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
