// SPDX-License-Identifier: Apache-2.0
// The box's operator: turns control-channel requests (docs/control-protocol.md) and presses of the
// panel's button into Pipeline operations, lists and serves recorded takes, and shows the state
// on the status LED. The control server's thread, the button's thread and the daemon's main loop
// call in; every method is thread-safe.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "skincap/firmware/bounded_queue.hpp"
#include "skincap/firmware/config.hpp"
#include "skincap/firmware/pipeline.hpp"
#include "skincap/hal/panel/panel.hpp"
#include "skincap/net/control/control.hpp"

namespace skincap::firmware {

struct ControllerCounters {
    uint64_t commands = 0;  // requests handled
    uint64_t refused = 0;   // of them answered ok=false
    uint64_t short_presses = 0, long_presses = 0;
    uint64_t presses_ignored = 0;  // a press while the last one's action still ran
};

class Controller {
  public:
    // Borrows the pipeline (and its configuration's record_dir, panel settings).
    Controller(Pipeline& pipeline, const DaemonConfig& config);
    ~Controller();
    Controller(const Controller&) = delete;
    Controller& operator=(const Controller&) = delete;

    // The control server's Handler: status, rest, start, stop, stream, takes, files, fetch.
    net::control::Reply handle(const net::control::Request& request);
    // The button's callback: a short press captures the rest pose (after the panel's countdown),
    // a long press starts a take (named take-UTCSTAMP) or stops the running one. The action runs
    // on the controller's own worker, so the button's thread never waits.
    void on_press(hal::panel::Press press);
    // Borrows the LED (nullptr: none); tick() keeps its pattern to the state.
    void set_led(hal::panel::StatusLed* led);
    // From the daemon's main loop: the LED's pattern; a fault is shown while no pair came for 2 s
    // after the capture started, for 3 s after a failed rest capture, and while tracking is lost
    // (CoreHealth::lost).
    void tick(int64_t now_ns);
    hal::panel::LedPattern led_pattern() const;

    // The "state" object every reply carries.
    nlohmann::json state_json() const;
    ControllerCounters counters() const;

  private:
    net::control::Reply rest(const nlohmann::json& args);
    net::control::Reply start(const nlohmann::json& args);
    net::control::Reply takes() const;
    net::control::Reply files(const nlohmann::json& args) const;
    net::control::Reply fetch(const nlohmann::json& args) const;
    net::control::Reply refuse(const std::string& why) const;
    net::control::Reply done(nlohmann::json body = nlohmann::json::object()) const;
    // A take's folder below record_dir, or an error (bad name, missing, being recorded).
    Result<std::filesystem::path> take_dir(const nlohmann::json& args) const;
    void worker_loop();

    Pipeline& pipeline_;
    DaemonConfig cfg_;
    mutable std::mutex mu_;
    mutable ControllerCounters counters_;  // refuse() counts from const handlers
    hal::panel::StatusLed* led_ = nullptr;
    hal::panel::LedPattern pattern_ = hal::panel::LedPattern::off;
    int64_t fault_until_ns_ = 0;
    int64_t last_pair_change_ns_ = -1;
    uint64_t last_paired_ = 0;
    std::atomic<bool> rest_failed_{false};
    BoundedQueue<hal::panel::Press> presses_{1};
    std::atomic<bool> busy_{false};
    std::thread worker_;
};

}  // namespace skincap::firmware
