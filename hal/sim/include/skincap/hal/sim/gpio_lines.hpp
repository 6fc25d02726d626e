// SPDX-License-Identifier: Apache-2.0
// Sim GPIO lines: hal's line interfaces (skincap/hal/line.hpp) without a device, for tests, the
// jitter benchmark and the daemon's panel in simulation. (SimLine, sim_line.hpp, is another
// thing: the sim trigger's wire to the sim cameras.)
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/line.hpp"

namespace skincap::hal::sim {

// The sim output: records when each set() was called (CLOCK_MONOTONIC, read inside set()) into
// memory reserved up front, so recording costs no allocation on the pulse thread.
class RecordingLine final : public OutputLine {
  public:
    struct Change {
        int64_t t_ns = 0;
        bool high = false;
    };
    explicit RecordingLine(size_t capacity, std::string name = "sim-line");
    const std::string& name() const override { return name_; }
    Status set(bool high) override;
    std::vector<Change> changes() const;
    uint64_t overflow() const;  // changes not recorded (capacity reached)
    bool level() const;

  private:
    std::string name_;
    mutable std::mutex mu_;
    std::vector<Change> changes_;
    uint64_t overflow_ = 0;
    bool level_ = false;
};

// The sim input: a test pushes edges, the monitor thread takes them.
class ScriptedInputLine final : public InputLine {
  public:
    explicit ScriptedInputLine(std::string name = "sim-input") : name_(std::move(name)) {}
    const std::string& name() const override { return name_; }
    Result<LineEvent> wait_event(int64_t timeout_ns) override;
    void push(const LineEvent& e);

  private:
    std::string name_;
    std::mutex mu_;
    std::condition_variable cv_;
    std::vector<LineEvent> events_;
};

}  // namespace skincap::hal::sim
