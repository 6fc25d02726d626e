// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/panel/panel.hpp"

#include <algorithm>
#include <chrono>
#include <limits>

#include "skincap/hal/backend/monotonic.hpp"

namespace skincap::hal::panel {
namespace {

constexpr int64_t kButtonWaitNs = 10'000'000;     // a long press fires at most this late
constexpr int64_t kErrorBackoffNs = 100'000'000;  // after a failing line call
constexpr int64_t kNever = std::numeric_limits<int64_t>::max();

// libstdc++'s steady_clock is CLOCK_MONOTONIC, and its condition_variable waits on that clock
// (pthread_cond_clockwait), so an absolute monotonic_ns() deadline maps directly.
std::chrono::steady_clock::time_point at_monotonic(int64_t t_ns) {
    return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(t_ns));
}

// A pattern: lit for on_ns at the start of each period_ns; period_ns 0 is steady (lit iff on_ns).
struct Shape {
    int64_t on_ns = 0;
    int64_t period_ns = 0;
};

Shape shape(LedPattern p) {
    switch (p) {
        case LedPattern::off:
            return {0, 0};
        case LedPattern::idle:
            return {100'000'000, 2'000'000'000};
        case LedPattern::waiting:
            return {500'000'000, 1'000'000'000};
        case LedPattern::tracking:
            return {1, 0};
        case LedPattern::recording:
            return {800'000'000, 1'000'000'000};
        case LedPattern::fault:
            return {100'000'000, 200'000'000};
    }
    return {0, 0};
}

int64_t phase_of(int64_t t_ns, int64_t period_ns) {
    const int64_t ph = t_ns % period_ns;
    return ph < 0 ? ph + period_ns : ph;
}

}  // namespace

// ---- PressClassifier ----

void PressClassifier::edge(const LineEvent& e) {
    const int64_t t = std::max({e.timestamp_ns, now_, last_edge_ns_});
    last_edge_ns_ = t;
    pending_.push_back(LineEvent{t, e.rising});
}

std::optional<Press> PressClassifier::poll(int64_t now_ns) {
    while (!pending_.empty() && pending_.front().timestamp_ns <= now_ns) {
        const LineEvent e = pending_.front();
        pending_.pop_front();
        advance(e.timestamp_ns);
        apply(e.timestamp_ns, e.rising != config_.active_low);
    }
    advance(now_ns);
    if (due_.empty()) {
        return std::nullopt;
    }
    const Press p = due_.front();
    due_.pop_front();
    return p;
}

void PressClassifier::advance(int64_t t_ns) {
    t_ns = std::max(t_ns, now_);
    // The raw level counts once stable for debounce_ns (raw_since_ is a real edge here: the raw
    // level differs from the debounced one only after an edge).
    if (raw_pressed_ != stable_pressed_ && t_ns - raw_since_ >= config_.debounce_ns) {
        stable_pressed_ = raw_pressed_;
        if (stable_pressed_) {
            press_start_ns_ = raw_since_;
            long_fired_ = false;
        } else {
            if (!long_fired_) {
                due_.push_back(Press::short_press);  // R - P < long_press_ns, else it had fired
            }
            long_fired_ = false;
        }
    }
    if (stable_pressed_ && raw_pressed_ && !long_fired_ &&
        t_ns - press_start_ns_ >= config_.long_press_ns) {
        due_.push_back(Press::long_press);
        long_fired_ = true;
    }
    now_ = t_ns;
}

void PressClassifier::apply(int64_t t_ns, bool raw_pressed) {
    if (raw_pressed == raw_pressed_) {
        ++bounces_;  // the opposite edge was lost: the level went away and came back
    } else {
        if (raw_since_ != INT64_MIN && t_ns - raw_since_ < config_.debounce_ns) {
            ++bounces_;
        }
        raw_pressed_ = raw_pressed;
    }
    raw_since_ = t_ns;
}

// ---- Button ----

Result<std::unique_ptr<Button>> Button::start(std::unique_ptr<InputLine> line,
                                              const ButtonConfig& config,
                                              std::function<void(Press)> on_press) {
    if (!line) {
        return make_error(Errc::invalid_argument, "button: no input line");
    }
    if (config.debounce_ns < 0 || config.long_press_ns <= config.debounce_ns) {
        return make_error(Errc::invalid_argument,
                          "button " + line->name() +
                              ": debounce_ns >= 0 and long_press_ns > debounce_ns required");
    }
    std::unique_ptr<Button> b(new Button(std::move(line), config, std::move(on_press)));
    b->thread_ = std::thread([p = b.get()] { p->run(); });
    return b;
}

Button::Button(std::unique_ptr<InputLine> line, const ButtonConfig& config,
               std::function<void(Press)> on_press)
    : line_(std::move(line)), classifier_(config), on_press_(std::move(on_press)) {}

Button::~Button() {
    stop();
}

void Button::stop() {
    {
        std::lock_guard lock(mu_);
        stop_ = true;
    }
    stop_cv_.notify_all();
    std::lock_guard join_lock(join_mu_);
    if (thread_.joinable()) {
        thread_.join();
    }
}

Button::ButtonCounters Button::counters() const {
    return ButtonCounters{short_presses_.load(), long_presses_.load(), bounces_.load(),
                          line_errors_.load()};
}

void Button::run() {
    for (;;) {
        {
            std::lock_guard lock(mu_);
            if (stop_) {
                return;
            }
        }
        // Poll only up to a time whose edges have all been taken, so none is taken late: edges
        // stamped before this wait began were queued before it (the line's queue is in stamp
        // order), so they have been taken once it returns nothing, or an edge stamped later.
        const int64_t wait_start = monotonic_ns();
        auto e = line_->wait_event(kButtonWaitNs);
        int64_t now = wait_start;
        if (e) {
            classifier_.edge(*e);
            now = std::min(now, e->timestamp_ns);
        } else if (e.error().code != Errc::timeout) {
            ++line_errors_;
            std::unique_lock lock(mu_);
            stop_cv_.wait_for(lock, std::chrono::nanoseconds(kErrorBackoffNs),
                              [&] { return stop_; });
            continue;
        }
        while (const auto p = classifier_.poll(now)) {
            ++(*p == Press::long_press ? long_presses_ : short_presses_);
            if (on_press_) {
                on_press_(*p);
            }
        }
        bounces_ = classifier_.bounces();
    }
}

// ---- LED patterns ----

const char* led_pattern_name(LedPattern p) {
    switch (p) {
        case LedPattern::off:
            return "off";
        case LedPattern::idle:
            return "idle";
        case LedPattern::waiting:
            return "waiting";
        case LedPattern::tracking:
            return "tracking";
        case LedPattern::recording:
            return "recording";
        case LedPattern::fault:
            return "fault";
    }
    return "?";
}

bool led_level(LedPattern p, int64_t t_ns) {
    const Shape s = shape(p);
    if (s.period_ns == 0) {
        return s.on_ns > 0;
    }
    return phase_of(t_ns, s.period_ns) < s.on_ns;
}

int64_t led_next_change_ns(LedPattern p, int64_t t_ns) {
    const Shape s = shape(p);
    if (s.period_ns == 0) {
        return kNever;
    }
    const int64_t ph = phase_of(t_ns, s.period_ns);
    const int64_t base = t_ns - ph;
    return ph < s.on_ns ? base + s.on_ns : base + s.period_ns;
}

// ---- StatusLed ----

Result<std::unique_ptr<StatusLed>> StatusLed::start(std::unique_ptr<OutputLine> line,
                                                    bool active_low) {
    if (!line) {
        return make_error(Errc::invalid_argument, "status led: no output line");
    }
    std::unique_ptr<StatusLed> led(new StatusLed(std::move(line), active_low));
    led->thread_ = std::thread([p = led.get()] { p->run(); });
    return led;
}

StatusLed::StatusLed(std::unique_ptr<OutputLine> line, bool active_low)
    : line_(std::move(line)), active_low_(active_low), origin_ns_(monotonic_ns()) {}

StatusLed::~StatusLed() {
    stop();
}

void StatusLed::set(LedPattern p) {
    {
        std::lock_guard lock(mu_);
        if (stop_ || p == pattern_) {
            return;
        }
        pattern_ = p;
        origin_ns_ = monotonic_ns();
        ++generation_;
    }
    cv_.notify_all();
}

LedPattern StatusLed::pattern() const {
    std::lock_guard lock(mu_);
    return pattern_;
}

int64_t StatusLed::phase_origin_ns() const {
    std::lock_guard lock(mu_);
    return origin_ns_;
}

StatusLed::LedCounters StatusLed::counters() const {
    std::lock_guard lock(mu_);
    return counters_;
}

void StatusLed::stop() {
    {
        std::lock_guard lock(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    std::lock_guard join_lock(join_mu_);
    if (thread_.joinable()) {
        thread_.join();
    }
    std::lock_guard lock(mu_);
    if (!stopped_) {
        stopped_ = true;
        pattern_ = LedPattern::off;
        written_ = false;  // write off even if the last write was off
        write(false);
    }
}

void StatusLed::write(bool lit) {
    if (written_ && lit == lit_) {
        return;
    }
    if (line_->set(lit != active_low_)) {
        lit_ = lit;
        written_ = true;
        ++counters_.changes;
    } else {
        ++counters_.line_errors;
    }
}

void StatusLed::run() {
    std::unique_lock lock(mu_);
    while (!stop_) {
        const uint64_t gen = generation_;
        const int64_t origin = origin_ns_;
        const LedPattern p = pattern_;
        const int64_t now = monotonic_ns();
        write(led_level(p, now - origin));
        int64_t deadline = kNever;
        const int64_t next = led_next_change_ns(p, now - origin);
        if (next != kNever) {
            deadline = origin + next;
        }
        if (!written_ || lit_ != led_level(p, now - origin)) {
            deadline = std::min(deadline, now + kErrorBackoffNs);  // retry a failed write
        }
        const auto woken = [&] { return stop_ || generation_ != gen; };
        if (deadline == kNever) {
            cv_.wait(lock, woken);
        } else {
            cv_.wait_until(lock, at_monotonic(deadline), woken);
        }
    }
}

}  // namespace skincap::hal::panel
