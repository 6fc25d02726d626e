// SPDX-License-Identifier: Apache-2.0
// The libgpiod transport: hal's line interfaces (skincap/hal/line.hpp) on libgpiod v1 lines.
#pragma once

#include <memory>
#include <string>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/line.hpp"

namespace skincap::hal::gpiod {

// libgpiod v1 lines. chip: a name ("gpiochip0"), path, label or number (gpiod_chip_open_lookup);
// line: an offset ("17") or a line name ("GPIO17"). A missing chip or line is Errc::not_found
// naming both. The output starts at idle_high.
Result<std::unique_ptr<OutputLine>> open_output_line(const std::string& chip,
                                                     const std::string& line,
                                                     const std::string& consumer, bool idle_high);
// Requests rising, falling or both edges (events on the others are not asked for).
Result<std::unique_ptr<InputLine>> open_input_line(const std::string& chip, const std::string& line,
                                                   const std::string& consumer, Edges edges);

}  // namespace skincap::hal::gpiod
