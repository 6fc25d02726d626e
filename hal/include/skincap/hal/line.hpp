// SPDX-License-Identifier: Apache-2.0
// GPIO lines as small interfaces, so one pulse scheduler, one edge monitor and the panel drive
// either a real line (the box: hal/gpiod's open_output_line / open_input_line) or a sim line
// (tests, the jitter benchmark: hal/sim's RecordingLine, ScriptedInputLine).
#pragma once

#include <cstdint>
#include <string>

#include "skincap/core/base/result.hpp"

namespace skincap::hal {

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

// Which edges an input reports (events on the others are not asked for).
enum class Edges { rising, falling, both };

}  // namespace skincap::hal
