// SPDX-License-Identifier: Apache-2.0
// Timing of the gpiod trigger's pulse schedule on this host: every edge's actual time (read inside
// the sim line's set(), as a gpiod ioctl would be) minus its deadline, over a train at 60 Hz
// (10 s by default; SKINCAP_JITTER_SECONDS overrides). Reports mean, p50, p99 and max lateness of
// all edges [us], missed slots and whether the thread got SCHED_FIFO.
// Baseline in the same binary: the same train with relative sleeps (sleep_for the period after
// each pulse), whose error grows with every pulse; the scheduler sleeps to absolute deadlines.
//   build/host/bench/bench_gpiod_jitter
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <thread>
#include <vector>

#include "skincap/hal/backend/pulse_scheduler.hpp"
#include "skincap/hal/sim/gpio_lines.hpp"

namespace {

using namespace skincap::hal;
using skincap::hal::sim::RecordingLine;

constexpr double kRateHz = 60.0;
constexpr int64_t kActiveNs = 4'000'000 - 14'260;  // 4 ms exposure on the IMX296

double seconds() {
    const char* s = std::getenv("SKINCAP_JITTER_SECONDS");
    const double v = s != nullptr ? std::atof(s) : 10.0;
    return v > 0 ? v : 10.0;
}

void report(benchmark::State& state, std::vector<int64_t> late_ns, uint64_t missed, bool rt) {
    std::sort(late_ns.begin(), late_ns.end());
    double sum = 0;
    for (int64_t v : late_ns) {
        sum += static_cast<double>(v);
    }
    const auto at = [&](double q) {
        return late_ns.empty() ? 0.0
                               : static_cast<double>(late_ns[static_cast<size_t>(
                                     q * static_cast<double>(late_ns.size() - 1))]) /
                                     1e3;
    };
    state.counters["edges"] = static_cast<double>(late_ns.size());
    state.counters["mean_us"] =
        late_ns.empty() ? 0.0 : sum / static_cast<double>(late_ns.size()) / 1e3;
    state.counters["p50_us"] = at(0.50);
    state.counters["p99_us"] = at(0.99);
    state.counters["max_us"] = at(1.0);
    state.counters["missed"] = static_cast<double>(missed);
    state.counters["sched_fifo"] = rt ? 1 : 0;
}

void BM_PulseScheduler(benchmark::State& state) {
    const int rt_priority = static_cast<int>(state.range(0));
    const auto slots = static_cast<uint64_t>(seconds() * kRateHz);
    for (auto _ : state) {
        RecordingLine line(2 * slots + 8);
        PulseScheduler s(line, rt_priority, 200'000);
        std::vector<uint64_t> driven;  // slot of each pulse (a skipped slot has none)
        driven.reserve(slots);
        auto on_edge = [&](uint64_t slot, int64_t) { driven.push_back(slot); };
        if (!s.start(PulseSchedule{kRateHz, kActiveNs, false, slots}, monotonic_ns() + 20'000'000,
                     on_edge)) {
            state.SkipWithError("start failed");
            return;
        }
        while (s.running()) {
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        s.stop();
        const auto ch = line.changes();  // [0] is the idle level set at start
        std::vector<int64_t> late;
        late.reserve(ch.size());
        for (size_t i = 0; i < driven.size() && 2 + 2 * i < ch.size(); ++i) {
            late.push_back(ch[1 + 2 * i].t_ns - s.active_deadline_ns(driven[i]));
            late.push_back(ch[2 + 2 * i].t_ns - s.idle_deadline_ns(driven[i]));
        }
        const PulseStats st = s.stats();
        report(state, std::move(late), st.missed_slots, st.realtime);
    }
}
// 0: SCHED_OTHER; 80: SCHED_FIFO 80 if this process may (root with CAP_SYS_NICE, or RLIMIT_RTPRIO).
BENCHMARK(BM_PulseScheduler)
    ->Arg(0)
    ->Arg(80)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

void BM_RelativeSleepBaseline(benchmark::State& state) {
    const auto slots = static_cast<uint64_t>(seconds() * kRateHz);
    const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / kRateHz));
    for (auto _ : state) {
        RecordingLine line(2 * slots + 8);
        (void)line.set(true);
        const int64_t t0 = monotonic_ns() + 20'000'000;
        std::this_thread::sleep_for(std::chrono::nanoseconds(t0 - monotonic_ns()));
        for (uint64_t k = 0; k < slots; ++k) {
            (void)line.set(false);
            std::this_thread::sleep_for(std::chrono::nanoseconds(kActiveNs));
            (void)line.set(true);
            std::this_thread::sleep_for(period - std::chrono::nanoseconds(kActiveNs));
        }
        const auto ch = line.changes();
        std::vector<int64_t> late;
        late.reserve(ch.size());
        for (uint64_t k = 0; 2 + 2 * k < ch.size(); ++k) {
            const int64_t on = t0 + std::llround(static_cast<double>(k) * 1e9 / kRateHz);
            late.push_back(ch[1 + 2 * k].t_ns - on);
            late.push_back(ch[2 + 2 * k].t_ns - (on + kActiveNs));
        }
        report(state, std::move(late), 0, false);
    }
}
BENCHMARK(BM_RelativeSleepBaseline)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
