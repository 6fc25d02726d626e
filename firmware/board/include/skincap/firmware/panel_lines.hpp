// SPDX-License-Identifier: Apache-2.0
// The panel on the box's real GPIO lines: hal/panel's Button and StatusLed on lines opened with
// hal/gpiod (libgpiod). A build without it (SKINCAP_WITH_GPIOD=OFF) has no real lines: both
// answer not_supported, saying so, and the daemon runs the panel only on sim lines.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "skincap/core/base/result.hpp"
#include "skincap/firmware/config.hpp"
#include "skincap/hal/panel/panel.hpp"

namespace skincap::firmware {

// Whether this build opens real gpio lines (SKINCAP_WITH_GPIOD).
bool have_gpio_lines();

// The button's input with both edges (consumer "skincapd-button"), the LED's output starting off
// (consumer "skincapd-led"). A missing chip or line is not_found naming both, as hal/gpiod's
// open_input_line / open_output_line report it.
Result<std::unique_ptr<hal::panel::Button>> open_button(
    const std::string& chip, const std::string& line, const hal::panel::ButtonConfig& config,
    std::function<void(hal::panel::Press)> on_press);
Result<std::unique_ptr<hal::panel::StatusLed>> open_status_led(const std::string& chip,
                                                               const std::string& line,
                                                               bool active_low);

struct Panel {
    std::unique_ptr<hal::panel::Button> button;
    std::unique_ptr<hal::panel::StatusLed> led;
};

// The configuration's panel: on the real lines (backend: hardware), or on sim lines (backend:
// sim: nothing presses that button; the LED's pattern goes to the journal).
Result<Panel> open_panel(const DaemonConfig& config,
                         std::function<void(hal::panel::Press)> on_press);

}  // namespace skincap::firmware
