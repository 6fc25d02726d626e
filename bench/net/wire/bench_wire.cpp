// SPDX-License-Identifier: Apache-2.0
// The wire format (docs/wire-format.md): encode and decode time per 800-vertex frame, and bytes
// per vertex over the simulator's 60 fps sequences (every byte of every datagram, keyframes every
// 60 frames included). Baseline: raw float32 x, y, z + 1 state byte per vertex (13 bytes) copied
// into the same fragments without coding.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <map>

#include "../../../tests/net/wire_sequence.hpp"
#include "skincap/net/wire/crc32c.hpp"
#include "skincap/net/wire/wire.hpp"

namespace {

using namespace skincap;

const net::testing::SimSequence& seq(core::Scenario s) {
    static std::map<core::Scenario, net::testing::SimSequence> cache;
    auto it = cache.find(s);
    if (it == cache.end())
        it = cache.emplace(s, net::testing::make_sequence(s, 240, 5)).first;
    return it->second;
}

void BM_Encode800(benchmark::State& state) {
    const auto& q = seq(core::Scenario::flexion);
    auto enc = net::Encoder::create({0x5EC0DE01, 1400, 60});
    size_t i = 0, bytes = 0, frames = 0;
    for (auto _ : state) {
        auto d = enc->encode(q.frames[i], {});
        for (const auto& g : *d)
            bytes += g.size();
        benchmark::DoNotOptimize(d);
        i = (i + 1) % q.frames.size();
        ++frames;
    }
    state.counters["bytes_per_vertex"] = double(bytes) / double(frames * 800);
}
BENCHMARK(BM_Encode800)->Unit(benchmark::kMicrosecond);

void BM_Decode800(benchmark::State& state) {
    const auto& q = seq(core::Scenario::flexion);
    auto enc = net::Encoder::create({0x5EC0DE01, 1400, 60});
    std::vector<std::vector<std::vector<uint8_t>>> dg;
    for (const auto& f : q.frames)
        dg.push_back(*enc->encode(f, {}));
    net::Decoder dec;
    size_t i = 0;
    uint64_t base = 0;
    int64_t rx = 0;
    for (auto _ : state) {
        // Frame ids keep rising across laps; the topology stays the same.
        for (auto g : dg[i]) {
            const uint64_t id = base + i;
            for (int k = 0; k < 8; ++k)
                g[16 + size_t(k)] = uint8_t(id >> (8 * k));
            // New checksum (the CRC field counts as zero); the copy, id rewrite and checksum are
            // timed too: a small upper-bound bias.
            std::fill(g.begin() + 52, g.begin() + 56, uint8_t(0));
            const uint32_t crc = net::crc32c(g);
            for (int k = 0; k < 4; ++k)
                g[52 + size_t(k)] = uint8_t(crc >> (8 * k));
            (void)dec.push(g, rx += 1000);
        }
        auto f = dec.pop_frame();
        benchmark::DoNotOptimize(f);
        if (++i == dg.size()) {
            i = 0;
            base += dg.size();
        }
    }
    const auto& c = dec.counters();
    if (c.frames_complete < uint64_t(state.iterations())) {
        std::fprintf(stderr, "complete %llu of %llu, malformed %llu late %llu dup %llu\n",
                     (unsigned long long)c.frames_complete, (unsigned long long)state.iterations(),
                     (unsigned long long)c.malformed, (unsigned long long)c.late,
                     (unsigned long long)c.duplicates);
        state.SkipWithError("frames did not decode");
    }
}
BENCHMARK(BM_Decode800)->Unit(benchmark::kMicrosecond);

void BM_BytesPerVertex(benchmark::State& state) {
    const auto s = static_cast<core::Scenario>(state.range(0));
    const auto& q = seq(s);
    double bpv = 0;
    for (auto _ : state) {
        auto enc = net::Encoder::create({0x5EC0DE01, 1400, 60});
        size_t bytes = 0, vertices = 0;
        for (const auto& f : q.frames) {
            const auto d = enc->encode(f, {});
            for (const auto& g : *d)
                bytes += g.size();
            vertices += f.pos_mm.size();
        }
        bpv = double(bytes) / double(vertices);
    }
    state.SetLabel(core::scenario_name(s));
    state.counters["bytes_per_vertex"] = bpv;
}
BENCHMARK(BM_BytesPerVertex)->DenseRange(0, 4)->Iterations(1)->Unit(benchmark::kMillisecond);

// Baseline: 13 bytes per vertex, copied into 1400-byte datagrams with the same 56-byte header.
void BM_BaselineRawFloat800(benchmark::State& state) {
    const auto& q = seq(core::Scenario::flexion);
    size_t i = 0, bytes = 0, frames = 0;
    for (auto _ : state) {
        const auto& f = q.frames[i];
        std::vector<std::vector<uint8_t>> out;
        const size_t per = (1400 - net::kHeaderBytes) / 13;
        for (size_t v = 0; v < f.pos_mm.size(); v += per) {
            const size_t n = std::min(per, f.pos_mm.size() - v);
            std::vector<uint8_t> d(net::kHeaderBytes + 13 * n);
            for (size_t k = 0; k < n; ++k) {
                std::memcpy(d.data() + net::kHeaderBytes + 13 * k, &f.pos_mm[v + k], 12);
                d[net::kHeaderBytes + 13 * k + 12] = static_cast<uint8_t>(f.state[v + k]);
            }
            bytes += d.size();
            out.push_back(std::move(d));
        }
        benchmark::DoNotOptimize(out);
        i = (i + 1) % q.frames.size();
        ++frames;
    }
    state.counters["bytes_per_vertex"] = double(bytes) / double(frames * 800);
}
BENCHMARK(BM_BaselineRawFloat800)->Unit(benchmark::kMicrosecond);

}  // namespace
