// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/capture/frame_pairing.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

namespace skincap::core {
namespace {

constexpr int64_t kPeriodNs = 16'666'667;  // 60 Hz
constexpr int64_t kLatencyNs = 150'000;    // trigger edge -> sensor timestamp
constexpr int64_t kTolNs = 1'000'000;

// A move-only payload that knows which edge it truly belongs to and counts live instances, so the
// tests see mis-pairs and leaked (never released) frames.
struct Token {
    int* live = nullptr;
    uint64_t truth = 0;  // index of the edge this frame was exposed for
    Token(int* l, uint64_t t) : live(l), truth(t) { ++*live; }
    Token(Token&& o) noexcept : live(std::exchange(o.live, nullptr)), truth(o.truth) {}
    Token& operator=(Token&& o) noexcept {
        if (this != &o) {
            reset();
            live = std::exchange(o.live, nullptr);
            truth = o.truth;
        }
        return *this;
    }
    Token(const Token&) = delete;
    Token& operator=(const Token&) = delete;
    ~Token() { reset(); }
    void reset() {
        if (live != nullptr) {
            --*live;
            live = nullptr;
        }
    }
};

using Pairer = FramePairer<Token>;
using Pair = FramePair<Token>;

PairingConfig config(uint32_t settle = 1) {
    PairingConfig c;
    c.tolerance_ns = kTolNs;
    c.expected_latency_ns = kLatencyNs;
    c.settle_edges = settle;
    c.max_pending_edges = 8;
    c.max_pending_frames = 8;
    c.max_ready_pairs = 64;
    return c;
}

int64_t edge_ns(uint64_t k) {
    return 1'000'000'000 + static_cast<int64_t>(k) * kPeriodNs;
}
int64_t frame_ns(uint64_t k) {
    return edge_ns(k) + kLatencyNs;
}

struct Fixture {
    int live = 0;
    Pairer pairer;
    std::vector<Pair> pairs;

    explicit Fixture(const PairingConfig& c = config()) : pairer(Pairer::create(c).value()) {}
    ~Fixture() {
        finish();  // what the test left in the pairer must be released too
        pairs.clear();
        EXPECT_EQ(live, 0) << "a frame was never released";
    }
    void edge(uint64_t k) { pairer.add_edge(100 + k, edge_ns(k)); }
    void frame(Side s, uint64_t cam_seq, uint64_t truth, int64_t ts_ns) {
        pairer.add_frame(s, cam_seq, ts_ns, Token(&live, truth));
    }
    void both(uint64_t k) {
        frame(Side::left, k, k, frame_ns(k));
        frame(Side::right, k, k, frame_ns(k));
    }
    void drain() {
        while (auto p = pairer.pop_pair()) {
            pairs.push_back(std::move(*p));
        }
    }
    void finish() {
        pairer.flush();
        drain();
    }
    // Trigger seqs of the pairs, checking each is correctly paired.
    std::vector<uint64_t> seqs() const {
        std::vector<uint64_t> out;
        for (const auto& p : pairs) {
            EXPECT_EQ(p.left.truth, p.right.truth);
            EXPECT_EQ(p.trigger_seq, 100 + p.left.truth);
            out.push_back(p.left.truth);
        }
        return out;
    }
};

std::vector<uint64_t> iota(uint64_t from, uint64_t to) {
    std::vector<uint64_t> v;
    for (uint64_t k = from; k < to; ++k) {
        v.push_back(k);
    }
    return v;
}

TEST(FramePairing, RejectsUnusableConfig) {
    auto c = config();
    c.tolerance_ns = 0;
    auto st = validate(c);
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.error().code, Errc::invalid_argument);
    EXPECT_NE(st.error().message.find("tolerance_ns"), std::string::npos);
    c = config();
    c.settle_edges = 8;  // == max_pending_edges
    EXPECT_FALSE(Pairer::create(c).ok());
    c = config();
    c.max_ready_pairs = 0;
    EXPECT_FALSE(validate(c).ok());
    EXPECT_TRUE(validate(config()).ok());
}

TEST(FramePairing, CleanStreamPairsEveryEdgeInOrder) {
    Fixture f;
    for (uint64_t k = 0; k < 20; ++k) {
        f.edge(k);
        f.both(k);
    }
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 20));
    const auto& c = f.pairer.counters();
    EXPECT_EQ(c.edges, 20u);
    EXPECT_EQ(c.pairs, 20u);
    EXPECT_EQ(c.frames_left, 20u);
    EXPECT_EQ(c.dropped_missing_left + c.dropped_missing_right + c.unmatched_frames, 0u);
    EXPECT_EQ(f.pairs[3].left_stamp.timestamp_ns, frame_ns(3));
    EXPECT_EQ(f.pairs[3].trigger_ns, edge_ns(3));
}

TEST(FramePairing, SettleEdgesSetsWhenAPairComesOut) {
    Fixture now(config(0));
    now.edge(0);
    now.both(0);
    EXPECT_EQ(now.pairer.ready_pairs(), 1u);  // settle 0: at once

    Fixture later(config(1));
    later.edge(0);
    later.both(0);
    EXPECT_EQ(later.pairer.ready_pairs(), 0u);  // waits for both cameras to move on
    later.edge(1);
    later.frame(Side::left, 1, 1, frame_ns(1));
    EXPECT_EQ(later.pairer.ready_pairs(), 0u);
    later.frame(Side::right, 1, 1, frame_ns(1));
    EXPECT_EQ(later.pairer.ready_pairs(), 1u);
    later.finish();
    EXPECT_EQ(later.seqs(), iota(0, 2));
}

TEST(FramePairing, DroppedFrameDropsOnlyItsPair) {
    Fixture f;
    for (uint64_t k = 0; k < 10; ++k) {
        f.edge(k);
        if (k != 3) {
            f.frame(Side::left, k, k, frame_ns(k));
        }
        if (k != 6) {
            f.frame(Side::right, k, k, frame_ns(k));
        }
    }
    f.finish();
    EXPECT_EQ(f.seqs(), (std::vector<uint64_t>{0, 1, 2, 4, 5, 7, 8, 9}));
    EXPECT_EQ(f.pairer.counters().dropped_missing_left, 1u);
    EXPECT_EQ(f.pairer.counters().dropped_missing_right, 1u);
    // The left camera numbers its frames 0..9 without 3: that is a sequence gap, counted.
    EXPECT_EQ(f.pairer.counters().sequence_gaps_left, 1u);
}

TEST(FramePairing, DuplicateFrameDropsThePair) {
    Fixture f;
    for (uint64_t k = 0; k < 6; ++k) {
        f.edge(k);
        f.both(k);
        if (k == 2) {
            f.frame(Side::right, k, k, frame_ns(k) + 1000);  // delivered twice
        }
    }
    f.finish();
    EXPECT_EQ(f.seqs(), (std::vector<uint64_t>{0, 1, 3, 4, 5}));
    EXPECT_EQ(f.pairer.counters().duplicates, 1u);
    EXPECT_EQ(f.pairer.counters().dropped_duplicate, 1u);
}

TEST(FramePairing, DuplicateAfterThePairWentOutIsCountedAndReleased) {
    Fixture f(config(0));
    f.edge(0);
    f.both(0);
    f.drain();
    f.frame(Side::left, 0, 0, frame_ns(0));
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 1));
    EXPECT_EQ(f.pairer.counters().duplicates, 1u);
    EXPECT_EQ(f.pairer.counters().late, 0u);
}

TEST(FramePairing, ArrivalOrderOfEdgesAndCamerasDoesNotMatter) {
    Fixture f;
    // Frames before their edges, right before left, edges in bursts.
    f.frame(Side::right, 0, 0, frame_ns(0));
    f.frame(Side::right, 1, 1, frame_ns(1));
    f.frame(Side::left, 0, 0, frame_ns(0));
    f.edge(0);
    f.edge(1);
    f.frame(Side::left, 1, 1, frame_ns(1));
    f.frame(Side::left, 2, 2, frame_ns(2));
    f.frame(Side::left, 3, 3, frame_ns(3));
    f.edge(2);
    f.frame(Side::right, 2, 2, frame_ns(2));
    f.edge(3);
    f.frame(Side::right, 3, 3, frame_ns(3));
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 4));
    EXPECT_EQ(f.pairer.counters().unmatched_frames, 0u);
}

TEST(FramePairing, ReorderWithinACameraNeedsSettleEdges) {
    // Left delivers frame 3 before frame 2.
    auto run = [](uint32_t settle, std::vector<uint64_t> expect, uint64_t late) {
        Fixture f(config(settle));
        for (uint64_t k = 0; k < 6; ++k) {
            f.edge(k);
            if (k != 2) {
                f.frame(Side::right, k, k, frame_ns(k));
            }
            if (k == 3) {
                f.frame(Side::right, 2, 2, frame_ns(2));
                f.frame(Side::left, 3, 3, frame_ns(3));
                f.frame(Side::left, 2, 2, frame_ns(2));
            } else if (k != 2) {
                f.frame(Side::left, k, k, frame_ns(k));
            }
        }
        f.finish();
        EXPECT_EQ(f.seqs(), expect) << "settle " << settle;
        EXPECT_EQ(f.pairer.counters().late, late) << "settle " << settle;
    };
    run(1, {0, 1, 3, 4, 5}, 1);  // edge 2 decided when left reached 3: its frame 2 is late
    run(2, iota(0, 6), 0);
}

TEST(FramePairing, CameraRestartingItsSequenceKeepsPairing) {
    Fixture f;
    for (uint64_t k = 0; k < 12; ++k) {
        f.edge(k);
        f.frame(Side::left, k, k, frame_ns(k));
        const uint64_t right_seq = k < 5 ? k + 1000 : k - 5;  // restarted at 0 on edge 5
        f.frame(Side::right, right_seq, k, frame_ns(k));
    }
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 12));
    EXPECT_EQ(f.pairer.counters().sequence_restarts_right, 1u);
    EXPECT_EQ(f.pairer.counters().sequence_restarts_left, 0u);
}

TEST(FramePairing, StalledCameraDropsItsEdgesThenRecovers) {
    Fixture f;  // max_pending_edges 8
    for (uint64_t k = 0; k < 60; ++k) {
        f.edge(k);
        f.frame(Side::left, k, k, frame_ns(k));
        if (k < 10 || k >= 40) {  // right camera silent for 30 edges
            f.frame(Side::right, k, k, frame_ns(k));
        }
        EXPECT_LE(f.pairer.pending_edges(), 8u);
        EXPECT_LE(f.live, 2 * 8 + 2 * 8 + 64);  // bounded however long the stall
    }
    f.finish();
    auto expect = iota(0, 10);
    const auto tail = iota(40, 60);
    expect.insert(expect.end(), tail.begin(), tail.end());
    EXPECT_EQ(f.seqs(), expect);
    const auto& c = f.pairer.counters();
    EXPECT_EQ(c.dropped_missing_right, 30u);
    EXPECT_GT(c.evicted_edges, 0u);
    EXPECT_EQ(c.edges, c.pairs + c.dropped_missing_right);
}

TEST(FramePairing, JitterWithinTolerancePairs) {
    Fixture f;
    std::mt19937_64 rng(7);
    std::uniform_int_distribution<int64_t> jitter(-kTolNs + 1, kTolNs - 1);
    for (uint64_t k = 0; k < 200; ++k) {
        f.edge(k);
        f.frame(Side::left, k, k, frame_ns(k) + jitter(rng));
        f.frame(Side::right, k, k, frame_ns(k) + jitter(rng));
        f.drain();
    }
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 200));
    EXPECT_EQ(f.pairer.counters().unmatched_frames, 0u);
}

TEST(FramePairing, FrameOutsideToleranceIsUnmatched) {
    Fixture f;
    for (uint64_t k = 0; k < 5; ++k) {
        f.edge(k);
        f.frame(Side::left, k, k, frame_ns(k) + (k == 2 ? kTolNs + 1 : 0));
        f.frame(Side::right, k, k, frame_ns(k) - (k == 4 ? 3 * kTolNs : 0));
    }
    f.finish();
    EXPECT_EQ(f.seqs(), (std::vector<uint64_t>{0, 1, 3}));
    EXPECT_EQ(f.pairer.counters().unmatched_frames, 2u);
    EXPECT_EQ(f.pairer.counters().dropped_missing_left, 1u);
    EXPECT_EQ(f.pairer.counters().dropped_missing_right, 1u);
}

TEST(FramePairing, LateFrameAfterItsEdgeWasDecided) {
    Fixture f;
    for (uint64_t k = 0; k < 6; ++k) {
        f.edge(k);
        f.frame(Side::right, k, k, frame_ns(k));
        if (k != 1) {
            f.frame(Side::left, k, k, frame_ns(k));
        }
        if (k == 4) {
            f.frame(Side::left, 1, 1, frame_ns(1));  // three edges too late
        }
    }
    f.finish();
    EXPECT_EQ(f.seqs(), (std::vector<uint64_t>{0, 2, 3, 4, 5}));
    EXPECT_EQ(f.pairer.counters().late, 1u);
    EXPECT_EQ(f.pairer.counters().dropped_missing_left, 1u);
}

TEST(FramePairing, FramesWaitForLateEdgesWithinBounds) {
    Fixture f;  // max_pending_frames 8
    for (uint64_t k = 0; k < 4; ++k) {
        f.both(k);  // the edge monitor lags four edges
    }
    for (uint64_t k = 0; k < 4; ++k) {
        f.edge(k);
    }
    for (uint64_t k = 10; k < 22; ++k) {
        f.frame(Side::left, k, k, frame_ns(k));  // 12 frames for edges that never come
    }
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 4));
    EXPECT_EQ(f.pairer.counters().evicted_frames, 4u);
    EXPECT_EQ(f.pairer.counters().unmatched_frames, 8u);  // the rest, at flush
}

TEST(FramePairing, LostEdgeLeavesItsFramesUnmatched) {
    Fixture f;
    for (uint64_t k = 0; k < 5; ++k) {
        if (k != 2) {
            f.edge(k);
        }
        f.both(k);
    }
    f.finish();
    EXPECT_EQ(f.seqs(), (std::vector<uint64_t>{0, 1, 3, 4}));
    EXPECT_EQ(f.pairer.counters().unmatched_frames, 2u);
}

TEST(FramePairing, ToleranceWiderThanHalfAPeriodIsAmbiguous) {
    auto c = config();
    c.tolerance_ns = kPeriodNs;
    Fixture f(c);
    f.edge(0);
    f.edge(1);
    f.frame(Side::left, 0, 0, edge_ns(0) + kPeriodNs / 2 + kLatencyNs);
    f.finish();
    EXPECT_EQ(f.pairer.counters().ambiguous_frames, 1u);
    EXPECT_TRUE(f.pairs.empty());
}

TEST(FramePairing, EdgeGoingBackInTimeIsIgnored) {
    Fixture f;
    f.edge(0);
    f.edge(1);
    f.pairer.add_edge(7, edge_ns(1));  // same time again
    f.pairer.add_edge(8, edge_ns(0));
    EXPECT_EQ(f.pairer.counters().edges_out_of_order, 2u);
    EXPECT_EQ(f.pairer.counters().edges, 2u);
    f.both(0);
    f.both(1);
    f.finish();
    EXPECT_EQ(f.seqs(), iota(0, 2));
}

TEST(FramePairing, UntakenPairsAreDroppedOldestFirst) {
    auto c = config(0);
    c.max_ready_pairs = 2;
    Fixture f(c);
    for (uint64_t k = 0; k < 5; ++k) {
        f.edge(k);
        f.both(k);
    }
    EXPECT_EQ(f.pairer.ready_pairs(), 2u);
    EXPECT_EQ(f.live, 4);  // the dropped pairs' frames are released at once
    f.finish();
    EXPECT_EQ(f.seqs(), iota(3, 5));
    EXPECT_EQ(f.pairer.counters().dropped_overflow, 3u);
}

// Property: across thousands of random fault sequences, no pair is ever mis-paired, every frame is
// released, pending state stays bounded, and every edge is accounted for exactly once.
TEST(FramePairing, NeverMisPairsUnderRandomFaults) {
    std::mt19937_64 rng(0x5ca1ab1e);
    auto uni = [&](int64_t lo, int64_t hi) {
        return std::uniform_int_distribution<int64_t>(lo, hi)(rng);
    };
    auto chance = [&](double p) { return std::bernoulli_distribution(p)(rng); };

    struct Event {
        int64_t deliver_ns;  // when it reaches the pairer
        int kind;            // 0 edge, 1 left frame, 2 right frame
        uint64_t seq;
        int64_t t_ns;
        uint64_t truth;
    };

    uint64_t total_pairs = 0, total_edges = 0;
    for (int run = 0; run < 3000; ++run) {
        PairingConfig c = config(static_cast<uint32_t>(uni(0, 3)));
        c.max_pending_edges = static_cast<size_t>(uni(4, 12));
        c.max_pending_frames = static_cast<size_t>(uni(1, 8));
        c.max_ready_pairs = static_cast<size_t>(uni(1, 8));
        c.settle_edges = std::min<uint32_t>(c.settle_edges, c.max_pending_edges - 1);
        int live = 0;
        auto pairer = Pairer::create(c).value();

        const int n = static_cast<int>(uni(1, 80));
        const double p_fault = std::uniform_real_distribution<double>(0.0, 0.4)(rng);
        std::vector<Event> ev;
        std::vector<int64_t> edge_t(n);
        std::vector<uint64_t> cam_seq(2, 0);
        std::vector<int> stall(2, 0);
        for (int k = 0; k < n; ++k) {
            // Trigger jitter up to a tenth of a period; frames within tolerance of their edge.
            edge_t[k] = k * kPeriodNs + uni(-kPeriodNs / 10, kPeriodNs / 10);
            const int64_t monitor_lag = chance(0.05) ? uni(0, 5 * kPeriodNs) : uni(0, 2'000'000);
            if (!(chance(p_fault) && chance(0.2))) {  // otherwise the edge is lost
                ev.push_back({edge_t[k] + monitor_lag, 0, 5000 + uint64_t(k), edge_t[k], 0});
            }
            for (int side = 0; side < 2; ++side) {
                if (stall[side] > 0) {
                    --stall[side];
                    continue;
                }
                if (chance(p_fault) && chance(0.05)) {
                    stall[side] = static_cast<int>(uni(1, 30));
                }
                if (chance(0.01)) {
                    cam_seq[side] = 0;  // camera restarted
                }
                const uint64_t seq = cam_seq[side]++;
                if (chance(p_fault) && chance(0.3)) {
                    continue;  // dropped
                }
                int64_t ts = edge_t[k] + kLatencyNs + uni(-kTolNs + 1, kTolNs - 1);
                if (chance(p_fault) && chance(0.1)) {
                    // Mistimed: outside tolerance of every edge (half a period away at most).
                    ts += (chance(0.5) ? 1 : -1) * uni(kTolNs + kPeriodNs / 10 + 1, kPeriodNs / 3);
                }
                int64_t delivery = ts + uni(0, kPeriodNs);  // mild reordering
                if (chance(p_fault) && chance(0.15)) {
                    delivery += uni(kPeriodNs, 10 * kPeriodNs);  // late
                }
                ev.push_back({delivery, 1 + side, seq, ts, uint64_t(k)});
                if (chance(p_fault) && chance(0.1)) {
                    const int64_t ts2 = edge_t[k] + kLatencyNs + uni(-kTolNs + 1, kTolNs - 1);
                    ev.push_back({delivery + uni(0, 3 * kPeriodNs), 1 + side, seq, ts2,
                                  uint64_t(k)});  // duplicate
                }
            }
        }
        std::stable_sort(ev.begin(), ev.end(), [](const Event& a, const Event& b) {
            return a.deliver_ns < b.deliver_ns;
        });

        std::vector<bool> paired(n, false);
        int64_t last_edge_seen = INT64_MIN;
        auto check = [&](const Pair& p) {
            ASSERT_EQ(p.left.truth, p.right.truth) << "run " << run;
            const uint64_t k = p.left.truth;
            ASSERT_EQ(p.trigger_seq, 5000 + k) << "run " << run;
            ASSERT_EQ(p.trigger_ns, edge_t[k]);
            ASSERT_FALSE(paired[k]) << "edge paired twice, run " << run;
            paired[k] = true;
            for (const auto& s : {p.left_stamp, p.right_stamp}) {
                ASSERT_LE(std::llabs(s.timestamp_ns - kLatencyNs - p.trigger_ns), kTolNs);
            }
        };
        for (const auto& e : ev) {
            if (e.kind == 0) {
                // The property concerns frames; edges themselves arrive in time order here.
                if (e.t_ns <= last_edge_seen) {
                    continue;
                }
                last_edge_seen = e.t_ns;
                pairer.add_edge(e.seq, e.t_ns);
            } else {
                pairer.add_frame(e.kind == 1 ? Side::left : Side::right, e.seq, e.t_ns,
                                 Token(&live, e.truth));
            }
            ASSERT_LE(live, static_cast<int>(2 * c.max_pending_edges + 2 * c.max_pending_frames +
                                             2 * c.max_ready_pairs));
            if (chance(0.7)) {
                while (auto p = pairer.pop_pair()) {
                    check(*p);
                }
            }
        }
        pairer.flush();
        while (auto p = pairer.pop_pair()) {
            check(*p);
        }
        ASSERT_EQ(live, 0) << "run " << run;
        const auto& k = pairer.counters();
        ASSERT_EQ(k.edges, k.pairs + k.dropped_missing_left + k.dropped_missing_right +
                               k.dropped_missing_both + k.dropped_duplicate)
            << "run " << run;
        total_pairs += k.pairs - k.dropped_overflow;
        total_edges += k.edges;
    }
    // The faults must leave most pairs intact, or the property says little.
    EXPECT_GT(total_pairs, total_edges / 3);
}

}  // namespace
}  // namespace skincap::core
