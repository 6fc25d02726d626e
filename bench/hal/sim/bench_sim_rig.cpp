// SPDX-License-Identifier: Apache-2.0
// The simulated rig end to end: sim trigger -> two sim cameras rendering core::SuitScene at
// 1456x1088 -> hal::PairedCapture, pairs per second. Baseline in the same binary: the same rig with
// a scene source that only fills the buffer, so the ratio is the renderer's share.
//   Stepped  virtual time, one thread: trigger, both renders (one after the other) and pairing.
//            The rig's ceiling on one core.
//   Live     real time at 60 Hz: the trigger's thread renders, the main thread pairs. What the
//            live simulated rig reaches; slots it cannot keep up with are skipped and counted.
//   Render   one view, for what limits the rest.
//   build/host/bench/bench_sim_rig
#include <benchmark/benchmark.h>

#include <cstring>
#include <memory>

#include "skincap/core/sim/scene.hpp"
#include "skincap/hal/paired_capture.hpp"
#include "skincap/hal/sim/scene_source.hpp"
#include "skincap/hal/sim/sim_clock.hpp"
#include "skincap/hal/sim/sim_rig.hpp"

namespace {

using namespace skincap;

class FillSource final : public hal::sim::SceneSource {
  public:
    void render(int view, int64_t, uint64_t frame_index, cv::Mat& out) override {
        out.setTo(static_cast<uint8_t>(frame_index * 2 + static_cast<uint64_t>(view)));
    }
};

const core::SuitScene& suit_scene() {
    static const core::SuitScene scene = [] {
        core::SceneConfig c;
        c.scenario = core::Scenario::flexion;
        c.seed = 1;
        auto s = core::SuitScene::create(c).value();
        cv::Mat warm;
        s.render(0, 0, 0, warm);  // the first render sets the renderer up: not part of a pair
        return s;
    }();
    return scene;
}

hal::sim::SimRigConfig rig_config() {
    hal::sim::SimRigConfig c;
    c.mode.size_px = {1456, 1088};
    c.mode.buffer_count = 4;
    c.train = hal::PulseTrain{60.0, 4000, 0};
    c.left.latency_ns = c.right.latency_ns = 150'000;
    return c;
}

core::PairingConfig pairing() {
    core::PairingConfig p;
    p.expected_latency_ns = 150'000;
    p.tolerance_ns = 2'000'000;
    return p;
}

void report(benchmark::State& state, uint64_t pairs, const core::PairingCounters& pc) {
    state.counters["pairs_per_s"] = benchmark::Counter(double(pairs), benchmark::Counter::kIsRate);
    state.counters["pairs"] = double(pairs);
    state.counters["dropped"] =
        double(pc.dropped_missing_left + pc.dropped_missing_right + pc.dropped_missing_both);
}

template <class Source>
void stepped(benchmark::State& state, Source& source) {
    hal::sim::SimClock clock(0);
    auto rig = hal::sim::SimRig::create(rig_config(), source, clock).value();
    auto cap = hal::PairedCapture::create(rig->cameras(), rig->trigger(), pairing()).value();
    if (!rig->start(hal::sim::RunMode::stepped)) {
        state.SkipWithError("rig did not start");
        return;
    }
    uint64_t pairs = 0;
    for (auto _ : state) {
        (void)rig->step();
        (void)cap->poll(0);
        while (auto p = cap->pop_pair()) {
            benchmark::DoNotOptimize(p->left.image().data);
            ++pairs;
        }
    }
    report(state, pairs, cap->counters());
}

template <class Source>
void live(benchmark::State& state, Source& source) {
    hal::SystemClock clock;
    auto rig = hal::sim::SimRig::create(rig_config(), source, clock).value();
    auto cap = hal::PairedCapture::create(rig->cameras(), rig->trigger(), pairing()).value();
    if (!rig->start(hal::sim::RunMode::live)) {
        state.SkipWithError("rig did not start");
        return;
    }
    uint64_t pairs = 0;
    for (auto _ : state) {  // one iteration = one pair out of the live rig
        bool got = false;
        while (!got) {
            (void)cap->poll(100'000'000);
            while (auto p = cap->pop_pair()) {
                benchmark::DoNotOptimize(p->left.image().data);
                ++pairs;
                got = true;
            }
        }
    }
    (void)rig->stop();
    report(state, pairs, cap->counters());
    state.counters["skipped_slots"] = double(rig->trigger().counters().missed_slots);
}

void BM_SimRig_Stepped_SuitScene(benchmark::State& state) {
    hal::sim::SuitSceneSource source(suit_scene());
    stepped(state, source);
}
void BM_SimRig_Stepped_FillBaseline(benchmark::State& state) {
    FillSource source;
    stepped(state, source);
}
void BM_SimRig_Live60Hz_SuitScene(benchmark::State& state) {
    hal::sim::SuitSceneSource source(suit_scene());
    live(state, source);
}
void BM_SimRig_Live60Hz_FillBaseline(benchmark::State& state) {
    FillSource source;
    live(state, source);
}
void BM_Render_OneView(benchmark::State& state) {
    cv::Mat out(1088, 1456, CV_8UC1);
    uint64_t k = 0;
    for (auto _ : state) {
        suit_scene().render(int(k % 2), int64_t(k) * 16'666'667, k, out);
        ++k;
        benchmark::DoNotOptimize(out.data);
    }
}

BENCHMARK(BM_SimRig_Stepped_SuitScene)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3);
BENCHMARK(BM_SimRig_Stepped_FillBaseline)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SimRig_Live60Hz_SuitScene)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3);
BENCHMARK(BM_SimRig_Live60Hz_FillBaseline)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2);
BENCHMARK(BM_Render_OneView)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
