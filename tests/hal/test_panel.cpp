// SPDX-License-Identifier: Apache-2.0
// The panel: press classification (pure, exact, against a reference computed from the header's
// definition over seeded random bouncing presses), the LED patterns (pure, every pattern's period
// and duty, all pairwise distinguishable), and the button and LED threads through the sim lines
// (the real lines' errors are firmware's: tests/firmware/test_panel_lines.cpp). Thread tests push
// edges stamped on CLOCK_MONOTONIC relative to now and wait for results with generous bounded
// timeouts; no timing upper bounds.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "skincap/hal/backend/monotonic.hpp"
#include "skincap/hal/panel/panel.hpp"
#include "skincap/hal/sim/gpio_lines.hpp"

namespace skincap::hal::panel {
namespace {

using sim::RecordingLine;
using sim::ScriptedInputLine;

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kT0 = 5'000 * kMs;  // an arbitrary origin for the pure tests

LineEvent fall(int64_t t) {
    return {t, false};
}
LineEvent rise(int64_t t) {
    return {t, true};
}

struct Timed {
    int64_t t_ns;
    Press press;
    bool operator==(const Timed&) const = default;
};

// Polls every step_ns over [from, to], collecting what each poll returns (all due presses).
std::vector<Timed> poll_range(PressClassifier& c, int64_t from, int64_t to, int64_t step_ns) {
    std::vector<Timed> out;
    for (int64_t t = from; t <= to; t += step_ns) {
        while (const auto p = c.poll(t)) {
            out.push_back({t, *p});
        }
    }
    return out;
}

// ---- PressClassifier ----

TEST(PressClassifier, CleanShortPressFiresWhenTheReleaseCounts) {
    PressClassifier c;  // active low, debounce 30 ms, long 1.5 s
    c.edge(fall(kT0));
    c.edge(rise(kT0 + 200 * kMs));
    EXPECT_FALSE(c.poll(kT0 + 30 * kMs - 1).has_value());
    EXPECT_FALSE(c.held());
    EXPECT_FALSE(c.poll(kT0 + 30 * kMs).has_value());
    EXPECT_TRUE(c.held());  // the pressed level counts after 30 ms stable
    EXPECT_FALSE(c.poll(kT0 + 230 * kMs - 1).has_value());
    EXPECT_EQ(c.poll(kT0 + 230 * kMs), Press::short_press);
    EXPECT_FALSE(c.held());
    EXPECT_FALSE(c.poll(kT0 + 10'000 * kMs).has_value());
    EXPECT_EQ(c.bounces(), 0u);
}

TEST(PressClassifier, LongPressFiresAtTheThresholdWhileHeldAndNothingAtRelease) {
    PressClassifier c;
    c.edge(fall(kT0));
    EXPECT_FALSE(c.poll(kT0 + 1'500 * kMs - 1).has_value());
    EXPECT_EQ(c.poll(kT0 + 1'500 * kMs), Press::long_press);
    EXPECT_TRUE(c.held());
    EXPECT_FALSE(c.poll(kT0 + 2'900 * kMs).has_value());
    c.edge(rise(kT0 + 3'000 * kMs));
    EXPECT_TRUE(poll_range(c, kT0 + 2'900 * kMs, kT0 + 6'000 * kMs, kMs).empty());
    EXPECT_FALSE(c.held());
    EXPECT_EQ(c.bounces(), 0u);
}

TEST(PressClassifier, JustBelowTheThresholdIsShort) {
    PressClassifier c;
    c.edge(fall(kT0));
    c.edge(rise(kT0 + 1'500 * kMs - 1));
    const auto got = poll_range(c, kT0, kT0 + 3'000 * kMs, kMs);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0], (Timed{kT0 + 1'530 * kMs, Press::short_press}));
}

TEST(PressClassifier, BouncesOnPressAndReleaseAreIgnoredAndCounted) {
    PressClassifier c;
    // Press: chatter for 4 ms (4 bounces), stable from 4 ms.
    for (int k = 0; k <= 4; ++k) {
        c.edge(k % 2 == 0 ? fall(kT0 + k * kMs) : rise(kT0 + k * kMs));
    }
    // Release at 200 ms: chatter for 2 ms (2 bounces), stable released from 202 ms.
    c.edge(rise(kT0 + 200 * kMs));
    c.edge(fall(kT0 + 201 * kMs));
    c.edge(rise(kT0 + 202 * kMs));
    const auto got = poll_range(c, kT0 - 10 * kMs, kT0 + 3'000 * kMs, kMs);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0], (Timed{kT0 + 232 * kMs, Press::short_press}));  // 202 ms + debounce
    EXPECT_EQ(c.bounces(), 6u);
}

TEST(PressClassifier, AGlitchWhileHeldDoesNotEndThePress) {
    PressClassifier c;
    c.edge(fall(kT0));
    c.edge(rise(kT0 + 500 * kMs));  // released for 10 ms: a bounce
    c.edge(fall(kT0 + 510 * kMs));
    const auto got = poll_range(c, kT0, kT0 + 2'000 * kMs, kMs);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0], (Timed{kT0 + 1'500 * kMs, Press::long_press}));  // timed from the press
    EXPECT_EQ(c.bounces(), 1u);
}

TEST(PressClassifier, AReleaseStraddlingTheThresholdIsDecidedWhenItCountsOrBounces) {
    {
        // Released 10 ms before the threshold and it counts: a short press, 1.49 s long.
        PressClassifier c;
        c.edge(fall(kT0));
        c.edge(rise(kT0 + 1'490 * kMs));
        const auto got = poll_range(c, kT0, kT0 + 3'000 * kMs, kMs);
        ASSERT_EQ(got.size(), 1u);
        EXPECT_EQ(got[0], (Timed{kT0 + 1'520 * kMs, Press::short_press}));
    }
    {
        // Released 10 ms before the threshold, back 15 ms later (a bounce): long, due then.
        PressClassifier c;
        c.edge(fall(kT0));
        c.edge(rise(kT0 + 1'490 * kMs));
        c.edge(fall(kT0 + 1'505 * kMs));
        c.edge(rise(kT0 + 2'000 * kMs));
        const auto got = poll_range(c, kT0, kT0 + 3'000 * kMs, kMs);
        ASSERT_EQ(got.size(), 1u);
        EXPECT_EQ(got[0], (Timed{kT0 + 1'505 * kMs, Press::long_press}));
        EXPECT_EQ(c.bounces(), 1u);
    }
}

TEST(PressClassifier, APressShorterThanTheDebounceIsIgnored) {
    PressClassifier c;
    c.edge(fall(kT0));
    c.edge(rise(kT0 + 30 * kMs - 1));
    EXPECT_TRUE(poll_range(c, kT0, kT0 + 3'000 * kMs, kMs).empty());
    EXPECT_FALSE(c.held());
    EXPECT_EQ(c.bounces(), 1u);
    // Exactly the debounce: it counts (and is a short press).
    c.edge(fall(kT0 + 4'000 * kMs));
    c.edge(rise(kT0 + 4'030 * kMs));
    const auto got = poll_range(c, kT0 + 3'000 * kMs, kT0 + 5'000 * kMs, kMs);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0], (Timed{kT0 + 4'060 * kMs, Press::short_press}));
    EXPECT_EQ(c.bounces(), 1u);
}

TEST(PressClassifier, TwoPressesInARowComeOutOfSuccessivePolls) {
    PressClassifier c;
    c.edge(fall(kT0));
    c.edge(rise(kT0 + 100 * kMs));
    c.edge(fall(kT0 + 300 * kMs));
    c.edge(rise(kT0 + 2'000 * kMs));
    c.edge(fall(kT0 + 2'100 * kMs));
    c.edge(rise(kT0 + 2'200 * kMs));
    // One late poll: all three are due; one per poll, oldest first.
    EXPECT_EQ(c.poll(kT0 + 10'000 * kMs), Press::short_press);
    EXPECT_EQ(c.poll(kT0 + 10'000 * kMs), Press::long_press);
    EXPECT_EQ(c.poll(kT0 + 10'000 * kMs), Press::short_press);
    EXPECT_FALSE(c.poll(kT0 + 10'000 * kMs).has_value());
}

TEST(PressClassifier, ActiveHighConfig) {
    ButtonConfig cfg;
    cfg.active_low = false;
    cfg.debounce_ns = 10 * kMs;
    cfg.long_press_ns = 500 * kMs;
    PressClassifier c(cfg);
    c.edge(rise(kT0));
    c.edge(fall(kT0 + 100 * kMs));
    c.edge(rise(kT0 + 1'000 * kMs));
    const auto got = poll_range(c, kT0, kT0 + 2'000 * kMs, kMs);
    ASSERT_EQ(got.size(), 2u);
    EXPECT_EQ(got[0], (Timed{kT0 + 110 * kMs, Press::short_press}));
    EXPECT_EQ(got[1], (Timed{kT0 + 1'500 * kMs, Press::long_press}));
    EXPECT_TRUE(c.held());
}

TEST(PressClassifier, ARepeatedLevelIsABounceAndRestartsTheDebounce) {
    PressClassifier c;
    c.edge(fall(kT0));
    c.edge(fall(kT0 + 20 * kMs));  // the rising edge between was lost
    c.edge(rise(kT0 + 200 * kMs));
    const auto got = poll_range(c, kT0, kT0 + 1'000 * kMs, kMs);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0], (Timed{kT0 + 230 * kMs, Press::short_press}));
    EXPECT_EQ(c.bounces(), 1u);
    // Held from the later edge: pressed counts at 20 + 30 ms, not at 30 ms.
    PressClassifier d;
    d.edge(fall(kT0));
    d.edge(fall(kT0 + 20 * kMs));
    EXPECT_FALSE(d.poll(kT0 + 49 * kMs).has_value());
    EXPECT_FALSE(d.held());
    EXPECT_FALSE(d.poll(kT0 + 50 * kMs).has_value());
    EXPECT_TRUE(d.held());
}

TEST(PressClassifier, EdgesAfterTheirPollAreTakenAsOfThatPoll) {
    PressClassifier c;
    EXPECT_FALSE(c.poll(kT0).has_value());
    c.edge(fall(kT0 - 10'000 * kMs));  // delivered late: taken as at kT0
    EXPECT_FALSE(c.poll(kT0 + 1'500 * kMs - 1).has_value());
    EXPECT_EQ(c.poll(kT0 + 1'500 * kMs), Press::long_press);
    // Edges stamped after the poll time wait for a later poll.
    PressClassifier d;
    d.edge(fall(kT0 + 100 * kMs));
    d.edge(rise(kT0 + 200 * kMs));
    EXPECT_FALSE(d.poll(kT0).has_value());
    EXPECT_FALSE(d.poll(kT0 + 229 * kMs).has_value());
    EXPECT_EQ(d.poll(kT0 + 230 * kMs), Press::short_press);
}

// Seeded random presses with bouncing contacts and glitches, polled at random times, against the
// header's definition computed directly: whatever the poll times, each press comes out of the
// first poll at or after its due time, and every bounce is counted.
TEST(PressClassifier, RandomBouncingPressesMatchTheDefinition) {
    std::mt19937_64 rng(20240611);
    auto uni = [&](int64_t lo, int64_t hi) {
        return std::uniform_int_distribution<int64_t>(lo, hi)(rng);
    };
    const ButtonConfig cfg;  // 30 ms, 1.5 s
    for (int trial = 0; trial < 200; ++trial) {
        PressClassifier c(cfg);
        std::vector<LineEvent> edges;
        struct Due {
            int64_t t_ns;
            Press press;
        };
        std::vector<Due> expected;
        uint64_t expected_bounces = 0;
        int64_t t = kT0 + uni(0, 100 * kMs);
        const int presses = static_cast<int>(uni(1, 4));
        for (int k = 0; k < presses; ++k) {
            // Press chatter: 2m+1 edges under 5 ms apart, ending pressed.
            const int m = static_cast<int>(uni(0, 4));
            for (int i = 0; i <= 2 * m; ++i) {
                edges.push_back({t, i % 2 == 1});
                t += i < 2 * m ? uni(100'000, 5 * kMs) : 0;
            }
            expected_bounces += 2 * m;
            const int64_t p = t;
            const size_t first_edge = edges.size() - 1;  // the one that begins the press
            // Hold; glitches (released under the debounce) at least 60 ms from anything else.
            const int64_t hold = uni(cfg.debounce_ns, 3'000 * kMs);
            for (int64_t g = p + 60 * kMs + uni(0, 400 * kMs); g + 60 * kMs < p + hold;
                 g += 60 * kMs + uni(0, 400 * kMs)) {
                const int64_t w = uni(100'000, cfg.debounce_ns - 1);
                edges.push_back(rise(g));
                edges.push_back(fall(g + w));
                ++expected_bounces;
                g += w;
            }
            t = p + hold;
            // Release chatter: 2n+1 edges, ending released.
            const int n = static_cast<int>(uni(0, 4));
            for (int i = 0; i <= 2 * n; ++i) {
                edges.push_back({t, i % 2 == 0});
                t += i < 2 * n ? uni(100'000, 5 * kMs) : 0;
            }
            expected_bounces += 2 * n;
            const int64_t r = t;
            if (r - p >= cfg.long_press_ns) {
                // Due at the threshold, or if released (a bounce) then, when pressed again:
                // the first instant at or after it of a pressed spell [edge, next edge].
                const int64_t threshold = p + cfg.long_press_ns;
                int64_t due = -1;
                for (size_t i = first_edge; i + 1 < edges.size() && due < 0; i += 2) {
                    if (edges[i + 1].timestamp_ns >= threshold) {
                        due = std::max(edges[i].timestamp_ns, threshold);
                    }
                }
                ASSERT_GE(due, 0);
                expected.push_back({due, Press::long_press});
            } else {
                expected.push_back({r + cfg.debounce_ns, Press::short_press});
            }
            t = r + cfg.debounce_ns + uni(0, 500 * kMs);  // the next press after a quiet spell
        }
        const int64_t end = t + 3'000 * kMs;
        // Edges are handed over in random batches; polls at random times in between.
        std::vector<Timed> got;
        size_t next = 0;
        for (int64_t now = kT0; now <= end; now += uni(100'000, 20 * kMs)) {
            while (next < edges.size() && edges[next].timestamp_ns <= now + uni(0, 50 * kMs)) {
                c.edge(edges[next++]);
            }
            while (const auto pr = c.poll(now)) {
                got.push_back({now, *pr});
            }
            // Each press comes out of the first poll at or after its due time.
            ASSERT_LE(got.size(), expected.size()) << "trial " << trial;
            for (size_t i = got.size(); i < expected.size(); ++i) {
                ASSERT_GT(expected[i].t_ns, now) << "trial " << trial << " press " << i;
            }
        }
        ASSERT_EQ(got.size(), expected.size()) << "trial " << trial;
        for (size_t i = 0; i < got.size(); ++i) {
            EXPECT_EQ(got[i].press, expected[i].press) << "trial " << trial << " press " << i;
            EXPECT_GE(got[i].t_ns, expected[i].t_ns) << "trial " << trial << " press " << i;
        }
        EXPECT_EQ(c.bounces(), expected_bounces) << "trial " << trial;
    }
}

// ---- LED patterns ----

struct Expected {
    LedPattern p;
    int64_t on_ns;      // lit at the start of each period
    int64_t period_ns;  // 0: steady
};

// As documented in panel.hpp and README.md's Hardware section.
const std::vector<Expected> kPatterns = {
    {LedPattern::off, 0, 0},
    {LedPattern::idle, 100 * kMs, 2'000 * kMs},
    {LedPattern::waiting, 500 * kMs, 1'000 * kMs},
    {LedPattern::tracking, 1, 0},
    {LedPattern::recording, 800 * kMs, 1'000 * kMs},
    {LedPattern::fault, 100 * kMs, 200 * kMs},
};

TEST(LedPattern, EachPatternHasItsDocumentedPeriodAndDuty) {
    for (const auto& e : kPatterns) {
        SCOPED_TRACE(led_pattern_name(e.p));
        if (e.period_ns == 0) {
            for (int64_t t = -3'000 * kMs; t <= 5'000 * kMs; t += 7 * kMs) {
                EXPECT_EQ(led_level(e.p, t), e.on_ns > 0);
                EXPECT_EQ(led_next_change_ns(e.p, t), std::numeric_limits<int64_t>::max());
            }
            continue;
        }
        // Walk the changes over four periods from just before the origin.
        std::vector<int64_t> changes;
        for (int64_t t = -1; t < 4 * e.period_ns;) {
            const int64_t n = led_next_change_ns(e.p, t);
            ASSERT_GT(n, t);
            EXPECT_EQ(led_level(e.p, n - 1), led_level(e.p, t));
            EXPECT_NE(led_level(e.p, n), led_level(e.p, t));
            changes.push_back(n);
            t = n;
        }
        ASSERT_EQ(changes.size(), 9u);  // on at 0, off, on, ... per period
        for (size_t k = 0; k < changes.size(); ++k) {
            const int64_t want = (k / 2) * e.period_ns + (k % 2 == 1 ? e.on_ns : 0);
            EXPECT_EQ(changes[k], static_cast<int64_t>(want)) << k;
        }
        // Duty over four periods, sampled each ms, and the same from a negative origin.
        for (const int64_t from : {int64_t{0}, -7 * e.period_ns}) {
            int64_t lit = 0;
            for (int64_t t = from; t < from + 4 * e.period_ns; t += kMs) {
                lit += led_level(e.p, t) ? 1 : 0;
            }
            EXPECT_EQ(lit * kMs, 4 * e.on_ns);
        }
        EXPECT_TRUE(led_level(e.p, 0));  // a new pattern shows at once
    }
}

// A technician does not know the phase: whatever the shift between two patterns, their levels
// over a 2 s window (every pattern's period divides it) differ at least 4 % of the time.
TEST(LedPattern, AllPatternsArePairwiseDistinguishable) {
    constexpr int64_t kStep = 10 * kMs, kWindow = 2'000 * kMs;
    auto samples = [&](LedPattern p, int64_t shift) {
        std::vector<bool> v;
        for (int64_t t = 0; t < kWindow; t += kStep) {
            v.push_back(led_level(p, t + shift));
        }
        return v;
    };
    for (size_t i = 0; i < kPatterns.size(); ++i) {
        for (size_t j = i + 1; j < kPatterns.size(); ++j) {
            const auto a = samples(kPatterns[i].p, 0);
            size_t least = a.size();
            for (int64_t shift = 0; shift < kWindow; shift += kStep) {
                const auto b = samples(kPatterns[j].p, shift);
                size_t diff = 0;
                for (size_t k = 0; k < a.size(); ++k) {
                    diff += a[k] != b[k] ? 1 : 0;
                }
                least = std::min(least, diff);
            }
            EXPECT_GE(least * 100, a.size() * 4)
                << led_pattern_name(kPatterns[i].p) << " vs " << led_pattern_name(kPatterns[j].p);
        }
    }
}

// ---- Button (thread, sim lines) ----

struct Presses {
    std::mutex mu;
    std::condition_variable cv;
    std::vector<Press> got;
    std::vector<int64_t> at_ns;  // CLOCK_MONOTONIC when the callback ran

    std::function<void(Press)> callback() {
        return [this](Press p) {
            {
                std::lock_guard lock(mu);
                got.push_back(p);
                at_ns.push_back(monotonic_ns());
            }
            cv.notify_all();
        };
    }
    // Waits (bounded, generously) for n presses in all.
    std::vector<Press> wait(size_t n) {
        std::unique_lock lock(mu);
        cv.wait_for(lock, std::chrono::seconds(20), [&] { return got.size() >= n; });
        return got;
    }
};

ButtonConfig fast_config() {
    ButtonConfig c;
    c.debounce_ns = 30 * kMs;
    c.long_press_ns = 400 * kMs;
    return c;
}

TEST(Button, ShortAndLongPressesReachTheCallback) {
    auto line = std::make_unique<ScriptedInputLine>("sim-button");
    ScriptedInputLine* in = line.get();
    Presses presses;
    auto b = Button::start(std::move(line), fast_config(), presses.callback());
    ASSERT_TRUE(b.ok()) << b.error().message;
    EXPECT_EQ((*b)->name(), "sim-button");

    int64_t t = monotonic_ns();
    in->push(fall(t));
    in->push(rise(t + 100 * kMs));  // stamped ahead: the classifier waits for that time
    ASSERT_EQ(presses.wait(1), std::vector<Press>{Press::short_press});

    t = monotonic_ns();
    in->push(fall(t));  // held, not released yet
    ASSERT_EQ(presses.wait(2), (std::vector<Press>{Press::short_press, Press::long_press}));
    {
        std::lock_guard lock(presses.mu);
        EXPECT_GE(presses.at_ns[1], t + 400 * kMs);  // never before the threshold
    }
    // The release after a long press produces nothing: the next press is the next callback.
    t = monotonic_ns();
    in->push(rise(t));
    in->push(fall(t + 100 * kMs));
    in->push(rise(t + 200 * kMs));
    ASSERT_EQ(presses.wait(3),
              (std::vector<Press>{Press::short_press, Press::long_press, Press::short_press}));
    const auto c = (*b)->counters();
    EXPECT_EQ(c.short_presses, 2u);
    EXPECT_EQ(c.long_presses, 1u);
    EXPECT_EQ(c.bounces, 0u);
    EXPECT_EQ(c.line_errors, 0u);
    (*b)->stop();
    (*b)->stop();  // idempotent
}

TEST(Button, BouncesAreCounted) {
    auto line = std::make_unique<ScriptedInputLine>();
    ScriptedInputLine* in = line.get();
    Presses presses;
    auto b = Button::start(std::move(line), fast_config(), presses.callback()).value();
    const int64_t t = monotonic_ns();
    for (int k = 0; k <= 4; ++k) {  // 4 bounces
        in->push(k % 2 == 0 ? fall(t + k * kMs) : rise(t + k * kMs));
    }
    in->push(rise(t + 100 * kMs));
    in->push(fall(t + 101 * kMs));  // 2 bounces
    in->push(rise(t + 102 * kMs));
    ASSERT_EQ(presses.wait(1), std::vector<Press>{Press::short_press});
    EXPECT_EQ(b->counters().bounces, 6u);
    EXPECT_EQ(b->counters().short_presses, 1u);
}

// Fails the first `failures` waits (or all, with failures < 0), then behaves as a scripted line.
class FlakyLine final : public InputLine {
  public:
    explicit FlakyLine(int failures) : failures_(failures) {}
    const std::string& name() const override { return inner_.name(); }
    Result<LineEvent> wait_event(int64_t timeout_ns) override {
        if (failures_ != 0) {
            if (failures_ > 0) {
                --failures_;
            }
            return make_error(Errc::io_error, "flaky: read failed");
        }
        return inner_.wait_event(timeout_ns);
    }
    ScriptedInputLine& inner() { return inner_; }

  private:
    std::atomic<int> failures_;
    ScriptedInputLine inner_;
};

TEST(Button, LineErrorsAreCountedAndTheThreadCarriesOn) {
    auto line = std::make_unique<FlakyLine>(3);
    FlakyLine* in = line.get();
    Presses presses;
    auto b = Button::start(std::move(line), fast_config(), presses.callback()).value();
    const int64_t t = monotonic_ns();
    in->inner().push(fall(t));
    in->inner().push(rise(t + 100 * kMs));
    ASSERT_EQ(presses.wait(1), std::vector<Press>{Press::short_press});
    EXPECT_EQ(b->counters().line_errors, 3u);
}

TEST(Button, ALineThatAlwaysFailsIsCountedAndStops) {
    Presses presses;
    auto b =
        Button::start(std::make_unique<FlakyLine>(-1), fast_config(), presses.callback()).value();
    for (int i = 0; i < 2000 && b->counters().line_errors < 2; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    EXPECT_GE(b->counters().line_errors, 2u);
    b->stop();
    const uint64_t n = b->counters().line_errors;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_EQ(b->counters().line_errors, n);  // the thread is gone
    EXPECT_TRUE(presses.wait(0).empty());
}

TEST(Button, RejectsBadArguments) {
    EXPECT_EQ(Button::start(nullptr, {}, {}).error().code, Errc::invalid_argument);
    ButtonConfig c;
    c.long_press_ns = c.debounce_ns;
    EXPECT_EQ(Button::start(std::make_unique<ScriptedInputLine>(), c, {}).error().code,
              Errc::invalid_argument);
    c = {};
    c.debounce_ns = -1;
    EXPECT_EQ(Button::start(std::make_unique<ScriptedInputLine>(), c, {}).error().code,
              Errc::invalid_argument);
    // No callback is allowed: presses are still counted.
    auto line = std::make_unique<ScriptedInputLine>();
    ScriptedInputLine* in = line.get();
    auto b = Button::start(std::move(line), fast_config(), {}).value();
    const int64_t t = monotonic_ns();
    in->push(fall(t));
    in->push(rise(t + 50 * kMs));
    for (int i = 0; i < 4000 && b->counters().short_presses == 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    EXPECT_EQ(b->counters().short_presses, 1u);
}

// ---- StatusLed (thread, RecordingLine) ----

struct Led {
    RecordingLine* line = nullptr;
    std::unique_ptr<StatusLed> led;
};

Led start_led(bool active_low = false, size_t capacity = 4096) {
    auto line = std::make_unique<RecordingLine>(capacity, "sim-led");
    Led l;
    l.line = line.get();
    l.led = StatusLed::start(std::move(line), active_low).value();
    return l;
}

// Waits (bounded, generously) until the line has recorded at least n changes.
std::vector<RecordingLine::Change> wait_changes(const RecordingLine& line, size_t n) {
    for (int i = 0; i < 4000 && line.changes().size() < n; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return line.changes();
}

bool wait_level(const RecordingLine& line, bool high) {
    for (int i = 0; i < 4000 && line.level() != high; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return line.level() == high;
}

// Whether the pattern shows `lit` somewhere in [lo, hi] (relative to its origin).
bool shows_somewhere(LedPattern p, bool lit, int64_t lo, int64_t hi) {
    for (int64_t t = lo; t <= hi; t = led_next_change_ns(p, t)) {
        if (led_level(p, t) == lit) {
            return true;
        }
    }
    return false;
}

TEST(StatusLed, StartsOffAndTrackingIsSteadyOn) {
    Led l = start_led();
    EXPECT_EQ(l.led->name(), "sim-led");
    auto ch = wait_changes(*l.line, 1);
    ASSERT_GE(ch.size(), 1u);
    EXPECT_FALSE(ch[0].high);
    EXPECT_EQ(l.led->pattern(), LedPattern::off);
    l.led->set(LedPattern::tracking);
    EXPECT_EQ(l.led->pattern(), LedPattern::tracking);
    ASSERT_TRUE(wait_level(*l.line, true));
    // Steady: nothing more however long it runs.
    const size_t n = l.line->changes().size();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_EQ(l.line->changes().size(), n);
    EXPECT_EQ(l.led->counters().changes, n);
    EXPECT_EQ(l.led->counters().line_errors, 0u);
}

TEST(StatusLed, ActiveLowLightsLow) {
    Led l = start_led(/*active_low=*/true);
    ASSERT_TRUE(wait_level(*l.line, true));  // off
    l.led->set(LedPattern::tracking);
    ASSERT_TRUE(wait_level(*l.line, false));
    l.led->stop();
    EXPECT_TRUE(l.line->level());  // left off
}

// The recorded changes follow the pattern from its origin: each recorded level is what the pattern
// shows at the recorded time, allowing the write to trail its deadline by up to 50 ms (a loaded
// host); never before it. Over the first second, at most the pattern's changes, and a few at least.
void expect_follows(LedPattern p, size_t per_second) {
    Led l = start_led();
    ASSERT_GE(wait_changes(*l.line, 1).size(), 1u);  // off at start
    l.led->set(p);
    const int64_t origin = l.led->phase_origin_ns();
    const size_t first = l.line->changes().size();
    auto ch = wait_changes(*l.line, first + per_second + 1);
    ch = l.line->changes();
    ASSERT_GT(ch.size(), first);
    // The pattern took effect at once: the line is written lit, just after set().
    size_t i0 = 0;
    while (i0 < ch.size() && ch[i0].t_ns < origin) {
        ++i0;
    }
    ASSERT_LT(i0, ch.size());
    EXPECT_TRUE(ch[i0].high);
    size_t in_first_second = 0;
    for (size_t i = i0; i < ch.size(); ++i) {
        const int64_t x = ch[i].t_ns - origin;
        EXPECT_TRUE(shows_somewhere(p, ch[i].high, std::max<int64_t>(0, x - 50 * kMs), x))
            << "change " << i << " at " << x << " ns";
        if (i > i0) {
            EXPECT_NE(ch[i].high, ch[i - 1].high);  // written only when it changes
        }
        in_first_second += x < 1'000 * kMs ? 1 : 0;
    }
    EXPECT_LE(in_first_second, per_second);
    EXPECT_GE(in_first_second, std::min<size_t>(per_second, 3));
    EXPECT_EQ(l.led->counters().line_errors, 0u);
    EXPECT_EQ(l.line->overflow(), 0u);
}

TEST(StatusLed, FaultFlashesAt5Hz) {
    expect_follows(LedPattern::fault, 10);  // on/off every 100 ms
}

TEST(StatusLed, RecordingWinksOffOnceASecond) {
    expect_follows(LedPattern::recording, 2);
}

TEST(StatusLed, SetRestartsThePhaseOnlyForANewPattern) {
    Led l = start_led();
    l.led->set(LedPattern::waiting);
    const int64_t o1 = l.led->phase_origin_ns();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    l.led->set(LedPattern::waiting);  // same: phase kept
    EXPECT_EQ(l.led->phase_origin_ns(), o1);
    l.led->set(LedPattern::fault);
    EXPECT_GT(l.led->phase_origin_ns(), o1);
    EXPECT_EQ(l.led->pattern(), LedPattern::fault);
}

TEST(StatusLed, StopLeavesTheLineOff) {
    Led l = start_led();
    l.led->set(LedPattern::tracking);
    ASSERT_TRUE(wait_level(*l.line, true));
    l.led->stop();
    EXPECT_FALSE(l.line->level());
    EXPECT_FALSE(l.line->changes().back().high);
    l.led->stop();                  // idempotent
    l.led->set(LedPattern::fault);  // ignored after stop
    EXPECT_EQ(l.led->pattern(), LedPattern::off);
    const size_t n = l.line->changes().size();
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    EXPECT_EQ(l.line->changes().size(), n);
    EXPECT_FALSE(l.line->level());
}

class FailingOutput final : public OutputLine {
  public:
    const std::string& name() const override { return name_; }
    Status set(bool) override {
        ++calls;
        return make_error(Errc::io_error, "failing: set failed");
    }
    std::atomic<int> calls{0};

  private:
    std::string name_ = "failing";
};

TEST(StatusLed, LineErrorsAreCountedNotFatal) {
    auto line = std::make_unique<FailingOutput>();
    FailingOutput* out = line.get();
    auto led = StatusLed::start(std::move(line)).value();
    led->set(LedPattern::tracking);  // steady: retried every 100 ms
    for (int i = 0; i < 4000 && led->counters().line_errors < 3; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    EXPECT_GE(led->counters().line_errors, 3u);
    EXPECT_EQ(led->counters().changes, 0u);
    led->stop();
    EXPECT_GE(out->calls.load(), 4);  // the final off was tried too
    EXPECT_EQ(StatusLed::start(nullptr).error().code, Errc::invalid_argument);
}

}  // namespace
}  // namespace skincap::hal::panel
