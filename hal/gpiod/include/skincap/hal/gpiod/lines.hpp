// The trigger's GPIO lines as small interfaces, so one pulse scheduler and one edge monitor drive
// either a real libgpiod line (the box) or a sim line (tests, the jitter benchmark).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "skincap/core/base/result.hpp"

namespace skincap::hal::gpiod {

// An output: the pulse thread sets its electrical level at each edge. Must not block for long.
class OutputLine {
  public:
    virtual ~OutputLine() = default;
    virtual const std::string& name() const = 0;
    virtual Status set(bool high) = 0;
};

struct LineEvent {
    int64_t timestamp_ns = 0;  // [ns, CLOCK_MONOTONIC]: the kernel's stamp on the box
    bool rising = false;
};

// An input: timestamped edges, taken by the trigger's monitor thread.
class InputLine {
  public:
    virtual ~InputLine() = default;
    virtual const std::string& name() const = 0;
    // The next edge, waiting up to timeout_ns; Errc::timeout when none came.
    virtual Result<LineEvent> wait_event(int64_t timeout_ns) = 0;
};

// libgpiod v1 lines. chip: a name ("gpiochip0"), path, label or number (gpiod_chip_open_lookup);
// line: an offset ("17") or a line name ("GPIO17"). A missing chip or line is Errc::not_found
// naming both. The output starts at idle_high.
Result<std::unique_ptr<OutputLine>> open_output_line(const std::string& chip,
                                                     const std::string& line,
                                                     const std::string& consumer, bool idle_high);
// Requests rising, falling or both edges (events on the others are not asked for).
enum class Edges { rising, falling, both };
Result<std::unique_ptr<InputLine>> open_input_line(const std::string& chip, const std::string& line,
                                                   const std::string& consumer, Edges edges);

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

}  // namespace skincap::hal::gpiod
