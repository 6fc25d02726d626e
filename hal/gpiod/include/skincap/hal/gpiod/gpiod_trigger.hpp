// SPDX-License-Identifier: Apache-2.0
// The box's trigger on libgpiod 1.6 lines: hal's LineTrigger (backend/line_trigger.hpp: the pulse
// train master and/or edge-timestamping slave) on the lines it opens. As master it drives the
// cameras' XTR line with a pulse train at the frame rate whose active (low) width gives the
// exposure; as slave it timestamps the edges of an external trigger input.
//   master         output_line set; edges are the active edges it drove (or, with input_line set
//                  too, the input wired back from the output: the kernel's timestamps)
//   slave          input_line only; start_pulses() answers not_supported
#pragma once

#include <memory>
#include <string>

#include "skincap/hal/backend/line_trigger.hpp"
#include "skincap/hal/gpiod/gpiod_lines.hpp"

namespace skincap::hal::gpiod {

struct GpiodTriggerConfig : LineTriggerConfig {
    GpiodTriggerConfig() { id = "gpiod-trigger"; }
    std::string chip = "gpiochip0";  // name, path, label or number
    std::string output_line;         // offset or name; empty: no output (slave)
    std::string input_line;          // offset or name; empty: report the driven edges
    std::string consumer = "skincapd";
};

class GpiodTrigger final : public LineTrigger {
  public:
    // Opens the configured lines on the chip: not_found naming chip and line when absent.
    static Result<std::unique_ptr<GpiodTrigger>> open(const GpiodTriggerConfig& config);
    // The same trigger on lines given by the caller (sim lines); either may be null.
    static Result<std::unique_ptr<GpiodTrigger>> create(const GpiodTriggerConfig& config,
                                                        std::unique_ptr<OutputLine> output,
                                                        std::unique_ptr<InputLine> input);

  private:
    using LineTrigger::LineTrigger;
};

}  // namespace skincap::hal::gpiod
