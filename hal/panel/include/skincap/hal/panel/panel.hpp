// SPDX-License-Identifier: Apache-2.0
// The box's on-board panel: one push button on a GPIO input (short press: capture the rest pose;
// long press: start / stop a take) and one status LED on a GPIO output, whose blink pattern tells
// the technician across the room what the box is doing. Pure logic (PressClassifier, led_level)
// is separate from the threads that drive the lines (Button, StatusLed), so the logic is tested
// deterministically and the threads through the sim lines (ScriptedInputLine, RecordingLine).
// Works on hal's line interfaces only (no device library): on the box the daemon opens the real
// lines (hal/gpiod) and hands them over.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/line.hpp"

namespace skincap::hal::panel {

enum class Press { short_press, long_press };

struct ButtonConfig {
    bool active_low = true;                 // pressed = line low (button to ground, pull-up)
    int64_t debounce_ns = 30'000'000;       // a level counts once stable this long (>= 0)
    int64_t long_press_ns = 1'500'000'000;  // held this long: a long press (> debounce_ns)
};

// Turns timestamped, possibly bouncing edges into presses. No thread, no clock: the caller feeds
// edges and polls with the time, so the result depends only on the edges and the poll times.
//
// Debounce, precisely. The raw level is the step function the edges describe (the button starts
// released). A raw level counts (becomes the debounced level) once it has been stable, with no
// edge, for debounce_ns; it is dated from the edge that began it, and known debounce_ns later.
// Every edge that ends a raw level held shorter than debounce_ns is one bounce (ignored; a press
// shorter than debounce_ns is one bounce, a contact chattering on release is one per edge). An
// edge repeating the current level (the opposite edge was lost) restarts the level: one bounce.
//
// A press is a debounced pressed level from edge P to the edge R that begins the debounced
// release; its duration is R - P. Released spells shorter than debounce_ns inside it are bounces
// and do not end it.
//   long press   due at P + long_press_ns while still held (raw level pressed): the LED can
//                acknowledge at once. Its release produces nothing. If the raw level is
//                released (not yet debounced) at P + long_press_ns, the press is decided when
//                that release counts (short) or turns out a bounce (long, due then).
//   short press  due when the release counts, at R + debounce_ns, if R - P < long_press_ns.
//
// poll(now_ns) takes the edges stamped at or before now_ns, in order, advances to now_ns and
// returns one due press; several due at once come out of successive polls, oldest first. Edges
// stamped after now_ns wait for a later poll. An edge stamped before an earlier poll's now_ns or
// before the previous edge (delivered late) is taken as at that time.
class PressClassifier {
  public:
    explicit PressClassifier(const ButtonConfig& config = {}) : config_(config) {}

    void edge(const LineEvent& e);
    std::optional<Press> poll(int64_t now_ns);

    uint64_t bounces() const { return bounces_; }
    bool held() const { return stable_pressed_; }  // the debounced level at the last poll
    const ButtonConfig& config() const { return config_; }

  private:
    void advance(int64_t t_ns);                  // no edge in (now_, t_ns]
    void apply(int64_t t_ns, bool raw_pressed);  // an edge at t_ns (after advance(t_ns))

    ButtonConfig config_;
    std::deque<LineEvent> pending_;  // edges not yet reached by poll(), stamps non-decreasing
    std::deque<Press> due_;
    int64_t now_ = INT64_MIN;  // the latest time advanced to
    int64_t last_edge_ns_ = INT64_MIN;
    bool raw_pressed_ = false;
    int64_t raw_since_ = INT64_MIN;  // the edge that began the raw level (MIN: never)
    bool stable_pressed_ = false;
    int64_t press_start_ns_ = 0;  // P of the debounced press
    bool long_fired_ = false;
    uint64_t bounces_ = 0;
};

// The button: a monitor thread takes the input line's edges, waiting at most 10 ms each time, and
// classifies them on CLOCK_MONOTONIC (the kernel stamps line events with it; sim edges must be
// stamped with monotonic_ns() too). It polls the classifier only up to a time whose edges it has
// all taken: the start of a wait that returned nothing (so a long press fires while still held,
// at most ~10 ms late), or the stamp of the edge taken, if earlier than its wait's start. So an
// edge already queued is never taken as late, and edges stamped ahead (sim) wait for their time.
// on_press runs on that thread: it must not block for long and must not stop or destroy the
// Button. A failing wait_event (other than a timeout) is counted; the thread waits 100 ms and
// carries on, without polling (edges queued meanwhile keep their stamps). The button is assumed
// released when start() is called.
class Button {
  public:
    struct ButtonCounters {
        uint64_t short_presses = 0;
        uint64_t long_presses = 0;
        uint64_t bounces = 0;
        uint64_t line_errors = 0;
    };

    // invalid_argument for no line, debounce_ns < 0 or long_press_ns <= debounce_ns.
    static Result<std::unique_ptr<Button>> start(std::unique_ptr<InputLine> line,
                                                 const ButtonConfig& config,
                                                 std::function<void(Press)> on_press);
    ~Button();
    Button(const Button&) = delete;
    Button& operator=(const Button&) = delete;

    void stop();  // idempotent; joins the thread (within ~10 ms)
    ButtonCounters counters() const;
    const std::string& name() const { return line_->name(); }

  private:
    Button(std::unique_ptr<InputLine> line, const ButtonConfig& config,
           std::function<void(Press)> on_press);
    void run();

    std::unique_ptr<InputLine> line_;
    PressClassifier classifier_;  // the thread's only
    std::function<void(Press)> on_press_;
    std::atomic<uint64_t> short_presses_{0}, long_presses_{0}, bounces_{0}, line_errors_{0};
    std::mutex mu_;  // stop_
    std::condition_variable stop_cv_;
    bool stop_ = false;
    std::mutex join_mu_;  // thread_ (stop() from two threads)
    std::thread thread_;
};

// The status LED's patterns. Each is periodic and starts, at its phase origin, with the LED on
// (so a change shows at once). Chosen so every pair differs in period or duty cycle by far more
// than an eye needs:
//   pattern    meaning                                   on / period          duty   rate
//   off        not running (or stopped)                  always off           0 %    -
//   idle       running, no rest model yet                100 ms / 2 s         5 %    0.5 Hz blip
//   waiting    waiting for the rest pose / countdown     500 ms / 1 s         50 %   1 Hz blink
//   tracking   tracking and streaming                    always on            100 %  -
//   recording  recording a take                          800 ms / 1 s         80 %   1 Hz off-wink
//   fault      a fault needs the technician              100 ms / 200 ms      50 %   5 Hz flash
enum class LedPattern { off, idle, waiting, tracking, recording, fault };

const char* led_pattern_name(LedPattern p);
// The LED's level (true: lit) at t_ns after the pattern's phase origin (any sign).
bool led_level(LedPattern p, int64_t t_ns);
// The first time after t_ns at which led_level changes; INT64_MAX for off and tracking.
int64_t led_next_change_ns(LedPattern p, int64_t t_ns);

// The LED: a thread sleeps (condition variable, absolute CLOCK_MONOTONIC deadline) until the
// pattern's next change or a set(), and drives the line (lit = high, or low with active_low).
// Starts off. A failing OutputLine::set is counted and retried 100 ms later (or at the next
// change, if sooner).
class StatusLed {
  public:
    struct LedCounters {
        uint64_t changes = 0;      // successful writes of a new level (the first: off at start)
        uint64_t line_errors = 0;  // OutputLine::set failed
    };

    static Result<std::unique_ptr<StatusLed>> start(std::unique_ptr<OutputLine> line,
                                                    bool active_low = false);
    ~StatusLed();
    StatusLed(const StatusLed&) = delete;
    StatusLed& operator=(const StatusLed&) = delete;

    // Thread-safe; takes effect at once. A different pattern restarts from its phase origin (LED
    // on, unless off); setting the pattern already shown keeps its phase, so a caller may set it
    // on every loop without freezing the blink. Ignored after stop().
    void set(LedPattern p);
    LedPattern pattern() const;
    // The CLOCK_MONOTONIC time the current pattern's phase began (tests compare against it).
    int64_t phase_origin_ns() const;
    void stop();  // idempotent; joins the thread and leaves the LED off
    LedCounters counters() const;
    const std::string& name() const { return line_->name(); }

  private:
    StatusLed(std::unique_ptr<OutputLine> line, bool active_low);
    void run();
    void write(bool lit);  // on the thread (or in stop() after the join)

    std::unique_ptr<OutputLine> line_;
    bool active_low_;
    mutable std::mutex mu_;  // everything below
    std::condition_variable cv_;
    LedPattern pattern_ = LedPattern::off;
    int64_t origin_ns_ = 0;
    uint64_t generation_ = 0;  // bumped by each set() that changes the pattern
    bool stop_ = false;
    bool stopped_ = false;
    bool lit_ = false;      // the level last written
    bool written_ = false;  // a level has been written successfully
    LedCounters counters_;
    std::mutex join_mu_;  // thread_ (stop() from two threads)
    std::thread thread_;
};

}  // namespace skincap::hal::panel
