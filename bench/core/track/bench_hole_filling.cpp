// SPDX-License-Identifier: Apache-2.0
// Hole filling (paper 6.4), measured the paper's way: the simulator's scenarios (20 mm squares,
// seed 3, 120 frames at 60 fps) are tracked; at every frame a seeded set of triangulated vertices
// (also triangulated at t-1) is hidden as single points and patches of up to 3x3, filled by each
// method and compared with the positions triangulated for them. Prints that table (per scenario,
// per patch size, overall), then a second one where each patch stays hidden for 30 frames with the
// fills fed back as the next t-1 (an occlusion that lasts: what drift each method has). Then
// times HoleFiller::fill per method on an 800-vertex frame (5.8 mm squares, as bench_tracker)
// with 30 % of its vertices hidden, next to a baseline: one pass of neighbour means over the
// hidden vertices.
//   build/host/bench/bench_hole_filling
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "skincap/core/sim/scene.hpp"
#include "skincap/core/track/hole_filling.hpp"
#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/tracker.hpp"

namespace {

using namespace skincap::core;

constexpr int kFrames = 120;
constexpr int kHold = 30;  // frames a patch stays hidden in the second table
constexpr int kPatchesPerFrame = 14;
constexpr FillMethod kMethods[] = {FillMethod::si, FillMethod::atd, FillMethod::tti};
constexpr Scenario kScenarios[] = {Scenario::rest, Scenario::bulge, Scenario::fast,
                                   Scenario::flexion, Scenario::occlusion};

struct Frame {
    std::shared_ptr<const MeshTopology> topo;
    std::vector<cv::Point3f> pos;
    std::vector<uint8_t> tri;  // state 0
};
using Sequence = std::vector<Frame>;

[[noreturn]] void die(const char* what, const skincap::Error& e) {
    std::fprintf(stderr, "%s: %s\n", what, e.message.c_str());
    std::exit(1);
}

// Renders and tracks frames [0, frames) of a scenario, from a rest model at t0.
Sequence track(Scenario s, double square_mm, uint64_t seed, int64_t t0_ns, int frames) {
    SceneConfig cfg;
    cfg.scenario = s;
    cfg.square_mm = square_mm;
    cfg.seed = seed;
    auto scene = SuitScene::create(cfg);
    if (!scene)
        die("scene", scene.error());
    cv::Mat left, right;
    scene->render(0, t0_ns, 0, left);
    scene->render(1, t0_ns, 0, right);
    auto rest = rest_model_from_images(left, right, scene->calibration(), square_mm, {}, {});
    if (!rest)
        die("rest model", rest.error());
    auto tracker = Tracker::create(*rest, scene->calibration(), {});
    if (!tracker)
        die("tracker", tracker.error());
    Sequence seq;
    MeshFrame mesh;
    for (int f = 0; f < frames; ++f) {
        const int64_t t = t0_ns + int64_t(f) * 1'000'000'000LL / 60;
        if (f > 0) {
            scene->render(0, t, uint64_t(f), left);
            scene->render(1, t, uint64_t(f), right);
        }
        if (!(*tracker)->track(left, right, uint64_t(f), t, mesh))
            std::exit(1);
        Frame fr{mesh.topology, mesh.pos_mm, {}};
        for (VertexState st : mesh.state)
            fr.tri.push_back(st == VertexState::triangulated);
        seq.push_back(std::move(fr));
    }
    return seq;
}

uint64_t splitmix(uint64_t& s) {
    uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

// Patch shapes (u extent, v extent); singles weighted up: the commonest hole.
constexpr std::array<std::array<int, 2>, 11> kShapes = {
    {{1, 1}, {1, 1}, {1, 1}, {2, 1}, {1, 2}, {2, 2}, {3, 1}, {1, 3}, {3, 2}, {2, 3}, {3, 3}}};

// Adds patches of vertices that are candidates (state 0 at t and t-1) to hidden, each patch id
// (>= 1) in patch_of. separate: a patch's 4-neighbours may not be hidden (each hole has its own
// known edge). Stops after `patches` patches or when hidden reaches max_hidden.
void hide_patches(const MeshTopology& topo, const std::vector<uint8_t>& candidate, uint64_t& rng,
                  int patches, size_t max_hidden, bool separate, std::vector<int>& patch_of,
                  std::vector<int>& patch_size) {
    const size_t n = topo.vertex_count();
    patch_of.assign(n, 0);
    patch_size.assign(1, 0);
    size_t hidden = 0;
    std::vector<int32_t> patch;
    for (int tries = 0;
         tries < patches * 30 && int(patch_size.size()) <= patches && hidden < max_hidden;
         ++tries) {
        const auto& shape = kShapes[splitmix(rng) % kShapes.size()];
        int32_t row = int32_t(splitmix(rng) % n);
        patch.clear();
        bool ok = true;
        for (int a = 0; a < shape[0] && ok; ++a) {
            int32_t v = row;
            for (int b = 0; b < shape[1] && ok; ++b) {
                ok = v >= 0 && candidate[size_t(v)] && !patch_of[size_t(v)];
                if (ok)
                    patch.push_back(v);
                v = ok ? topo.neighbours[size_t(v)][1] : -1;  // +v
            }
            row = topo.neighbours[size_t(row)][0];  // +u
        }
        for (size_t q = 0; q < patch.size() && ok && separate; ++q)
            for (int32_t j : topo.neighbours[size_t(patch[q])])
                ok = ok && (j < 0 || !patch_of[size_t(j)]);
        if (!ok)
            continue;
        const int id = int(patch_size.size());
        patch_size.push_back(int(patch.size()));
        for (int32_t v : patch)
            patch_of[size_t(v)] = id;
        hidden += patch.size();
    }
}

struct Stat {
    double sum = 0, sum2 = 0, max = 0;
    uint64_t n = 0;
    void add(double e) {
        sum += e;
        sum2 += e * e;
        max = std::max(max, e);
        ++n;
    }
    double mean() const { return n ? sum / double(n) : 0; }
    double sd() const {
        const double m = mean();
        return n ? std::sqrt(std::max(0.0, sum2 / double(n) - m * m)) : 0;
    }
};

int size_class(int size) {
    return size == 1 ? 0 : size <= 4 ? 1 : 2;
}
constexpr const char* kSizeClass[] = {"1 vertex", "2-4 vertices", "6-9 vertices"};

struct Table {
    // [scenario or overall][method]
    std::array<std::array<Stat, kFillMethodCount>, std::size(kScenarios) + 1> one_step, held,
        held_last;
    std::array<std::array<Stat, kFillMethodCount>, 3> by_size;
};

// Table 1: hidden for one frame; t-1 is the tracked (triangulated) frame.
void one_step(const Sequence& seq, size_t si, Table& tab) {
    HoleFiller filler;
    std::vector<uint8_t> candidate, prev_known, known, filled;
    std::vector<cv::Point3f> prev, pos;
    std::vector<int> patch_of, patch_size;
    uint64_t rng = 3 * 1000003 + si;
    for (size_t f = 1; f < seq.size(); ++f) {
        const Frame& cur = seq[f];
        const Frame& last = seq[f - 1];
        const size_t n = cur.topo->vertex_count(), n_last = last.pos.size();
        candidate.assign(n, 0);
        prev_known.assign(n, 0);
        prev.assign(n, {});
        for (size_t i = 0; i < n; ++i) {
            if (i < n_last) {
                prev[i] = last.pos[i];
                prev_known[i] = last.tri[i];
            }
            candidate[i] = cur.tri[i] && prev_known[i];
        }
        hide_patches(*cur.topo, candidate, rng, kPatchesPerFrame, n, true, patch_of, patch_size);
        known = cur.tri;
        for (size_t i = 0; i < n; ++i)
            if (patch_of[i])
                known[i] = 0;
        for (int m = 0; m < kFillMethodCount; ++m) {
            pos = cur.pos;
            if (!filler.fill(*cur.topo, FillMethod(m), prev, prev_known, pos, known, filled))
                std::exit(1);
            for (size_t i = 0; i < n; ++i) {
                if (!patch_of[i])
                    continue;
                const double e = cv::norm(pos[i] - cur.pos[i]);
                tab.one_step[si][size_t(m)].add(e);
                tab.one_step[std::size(kScenarios)][size_t(m)].add(e);
                tab.by_size[size_t(size_class(patch_size[size_t(patch_of[i])]))][size_t(m)].add(e);
            }
        }
    }
}

// Table 2: patches chosen at the start of each kHold-frame window stay hidden through it; each
// method's fills are its own t-1 for the next frame. Scored where the tracker still triangulates
// the vertex.
void held(const Sequence& seq, size_t si, Table& tab) {
    HoleFiller filler;
    std::vector<uint8_t> candidate, known, filled;
    std::vector<std::vector<uint8_t>> prev_known(kFillMethodCount);
    std::vector<std::vector<cv::Point3f>> prev(kFillMethodCount);
    std::vector<cv::Point3f> pos;
    std::vector<int> patch_of, patch_size;
    uint64_t rng = 7 * 1000003 + si;
    for (size_t start = 1; start + kHold <= seq.size(); start += kHold) {
        const Frame& first = seq[start];
        const Frame& before = seq[start - 1];
        const size_t n0 = first.topo->vertex_count();
        candidate.assign(n0, 0);
        for (size_t i = 0; i < n0 && i < before.pos.size(); ++i)
            candidate[i] = first.tri[i] && before.tri[i];
        hide_patches(*first.topo, candidate, rng, kPatchesPerFrame, n0, true, patch_of, patch_size);
        for (int m = 0; m < kFillMethodCount; ++m) {
            prev[size_t(m)] = before.pos;
            prev_known[size_t(m)] = before.tri;
        }
        for (size_t f = start; f < start + kHold; ++f) {
            const Frame& cur = seq[f];
            const size_t n = cur.topo->vertex_count();
            known = cur.tri;
            for (size_t i = 0; i < n0; ++i)
                if (patch_of[i])
                    known[i] = 0;
            for (int m = 0; m < kFillMethodCount; ++m) {
                auto& pk = prev_known[size_t(m)];
                auto& pp = prev[size_t(m)];
                pk.resize(n, 0);
                pp.resize(n);
                pos = cur.pos;
                if (!filler.fill(*cur.topo, FillMethod(m), pp, pk, pos, known, filled))
                    std::exit(1);
                for (size_t i = 0; i < n0; ++i) {
                    if (!patch_of[i] || !cur.tri[i])
                        continue;
                    const double e = cv::norm(pos[i] - cur.pos[i]);
                    for (size_t row : {si, std::size(kScenarios)}) {
                        tab.held[row][size_t(m)].add(e);
                        if (f + 1 == start + kHold)
                            tab.held_last[row][size_t(m)].add(e);
                    }
                }
                pp = pos;
                for (size_t i = 0; i < n; ++i)
                    pk[i] = known[i] ? 1 : filled[i] ? 2 : 0;  // 2: a fill fed back
            }
        }
    }
}

void print_rows(
    const char* title,
    const std::array<std::array<Stat, kFillMethodCount>, std::size(kScenarios) + 1>& t) {
    std::printf("%s\n%-10s %8s", title, "scenario", "n");
    for (FillMethod m : kMethods)
        std::printf("   %3s mean   sd   max", fill_method_name(m));
    std::printf("   [mm]\n");
    for (size_t r = 0; r < t.size(); ++r) {
        std::printf("%-10s %8llu",
                    r < std::size(kScenarios) ? scenario_name(kScenarios[r]) : "overall",
                    (unsigned long long)t[r][0].n);
        for (const Stat& s : t[r])
            std::printf("  %8.3f %5.3f %5.2f", s.mean(), s.sd(), s.max);
        std::printf("\n");
    }
}

const Table& table() {
    static const std::unique_ptr<Table> tab = [] {
        auto t = std::make_unique<Table>();
        for (size_t s = 0; s < std::size(kScenarios); ++s) {
            const Sequence seq = track(kScenarios[s], 20.0, 3, 0, kFrames);
            one_step(seq, s, *t);
            held(seq, s, *t);
        }
        std::printf(
            "\nHole filling (paper 6.4): triangulated vertices hidden, filled, compared with their "
            "triangulated positions.\n20 mm squares, seed 3, %d frames at 60 fps per scenario, up "
            "to %d separate patches (1x1 .. 3x3) a frame.\n\n",
            kFrames, kPatchesPerFrame);
        print_rows("Hidden for one frame (t-1 triangulated): error [mm]", t->one_step);
        std::printf("\nby patch size (all scenarios)\n");
        for (size_t c = 0; c < 3; ++c) {
            std::printf("%-12s %6llu", kSizeClass[c], (unsigned long long)t->by_size[c][0].n);
            for (const Stat& s : t->by_size[c])
                std::printf("  %8.3f %5.3f %5.2f", s.mean(), s.sd(), s.max);
            std::printf("\n");
        }
        std::printf("\n");
        print_rows("Hidden for 30 frames, fills fed back as t-1: error [mm] over the 30 frames",
                   t->held);
        std::printf("\n");
        print_rows("... at the 30th frame (0.5 s hidden)", t->held_last);
        std::printf("\n");
        std::fflush(stdout);
        return t;
    }();
    return *tab;
}

// The 800-vertex frame: bulge at its fastest (as bench_tracker), 5.8 mm squares, 30 % hidden.
struct Timed {
    Frame cur;
    std::vector<cv::Point3f> prev;
    std::vector<uint8_t> prev_known, known, hidden;
    size_t n_hidden = 0;
};

const Timed& timed() {
    static const std::unique_ptr<Timed> d = [] {
        const Sequence seq = track(Scenario::bulge, 5.8, 1, 1'000'000'000LL, 3);
        auto out = std::make_unique<Timed>();
        out->cur = seq[2];
        const size_t n = out->cur.topo->vertex_count();
        out->prev = seq[1].pos;
        out->prev_known = seq[1].tri;
        out->prev.resize(n);
        out->prev_known.resize(n, 0);
        std::vector<uint8_t> candidate(n);
        size_t state0 = 0;
        for (size_t i = 0; i < n; ++i) {
            candidate[i] = out->cur.tri[i] && out->prev_known[i];
            state0 += out->cur.tri[i];
        }
        std::vector<int> patch_of, patch_size;
        uint64_t rng = 3;
        hide_patches(*out->cur.topo, candidate, rng, 100000, state0 * 3 / 10, false, patch_of,
                     patch_size);
        out->known = out->cur.tri;
        out->hidden.assign(n, 0);
        for (size_t i = 0; i < n; ++i)
            if (patch_of[i])
                out->known[i] = 0, out->hidden[i] = 1, ++out->n_hidden;
        return out;
    }();
    return *d;
}

void BM_FillHoles(benchmark::State& state) {
    const FillMethod m = FillMethod(state.range(0));
    const Table& tab = table();
    const Timed& d = timed();
    HoleFiller filler;
    std::vector<cv::Point3f> pos = d.cur.pos;
    std::vector<uint8_t> filled;
    // Warm-up: the workspace takes its size here, later calls allocate nothing.
    if (!filler.fill(*d.cur.topo, m, d.prev, d.prev_known, pos, d.known, filled))
        state.SkipWithError("fill");
    size_t count = 0;
    // Filling in place again is the same work: hidden vertices' old positions are never read.
    for (auto _ : state) {
        auto n = filler.fill(*d.cur.topo, m, d.prev, d.prev_known, pos, d.known, filled);
        count = n.ok() ? *n : 0;
        benchmark::DoNotOptimize(pos.data());
    }
    Stat e;
    for (size_t i = 0; i < pos.size(); ++i)
        if (d.hidden[i])
            e.add(cv::norm(pos[i] - d.cur.pos[i]));
    state.SetLabel(fill_method_name(m));
    state.counters["vertices"] = double(d.cur.topo->vertex_count());
    state.counters["hidden"] = double(d.n_hidden);
    state.counters["filled"] = double(count);
    state.counters["err800_mean_mm"] = e.mean();
    state.counters["err800_sd_mm"] = e.sd();
    const Stat& all = tab.one_step[std::size(kScenarios)][size_t(m)];
    state.counters["err_mean_mm"] = all.mean();  // the table's overall row (20 mm squares)
    state.counters["err_sd_mm"] = all.sd();
}
BENCHMARK(BM_FillHoles)
    ->Arg(int(FillMethod::si))
    ->Arg(int(FillMethod::atd))
    ->Arg(int(FillMethod::tti))
    ->Unit(benchmark::kMicrosecond);

// Baseline: one pass of known-neighbour means over the hidden vertices (no rings, no
// relaxation), the least any filling does.
void BM_BaselineNeighbourMean(benchmark::State& state) {
    const Timed& d = timed();
    const MeshTopology& topo = *d.cur.topo;
    std::vector<cv::Point3f> pos = d.cur.pos;
    for (auto _ : state) {
        for (size_t i = 0; i < pos.size(); ++i) {
            if (d.known[i])
                continue;
            cv::Point3f sum{};
            int m = 0;
            for (int32_t j : topo.neighbours[i])
                if (j >= 0 && d.known[size_t(j)])
                    sum += pos[size_t(j)], ++m;
            if (m)
                pos[i] = sum * (1.0f / float(m));
        }
        benchmark::DoNotOptimize(pos.data());
    }
    state.counters["vertices"] = double(topo.vertex_count());
    state.counters["hidden"] = double(d.n_hidden);
}
BENCHMARK(BM_BaselineNeighbourMean)->Unit(benchmark::kMicrosecond);

}  // namespace
