// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/panel_lines.hpp"

#include "skincap/hal/sim/gpio_lines.hpp"
#if SKINCAP_HAVE_GPIOD
#include "skincap/hal/gpiod/gpiod_lines.hpp"
#endif

namespace skincap::firmware {
namespace {

#if !SKINCAP_HAVE_GPIOD
Error no_gpio(const char* what, const std::string& chip, const std::string& line) {
    return make_error(Errc::not_supported,
                      std::string(what) + ": gpio chip '" + chip + "' line '" + line +
                          "': this build has no gpio lines (built with SKINCAP_WITH_GPIOD=OFF); "
                          "set panel.enabled: false, or use a build with libgpiod");
}
#endif

}  // namespace

bool have_gpio_lines() {
    return SKINCAP_HAVE_GPIOD != 0;
}

Result<std::unique_ptr<hal::panel::Button>> open_button(
    const std::string& chip, const std::string& line, const hal::panel::ButtonConfig& config,
    std::function<void(hal::panel::Press)> on_press) {
#if SKINCAP_HAVE_GPIOD
    auto in = hal::gpiod::open_input_line(chip, line, "skincapd-button", hal::Edges::both);
    if (!in) {
        return make_error(in.error().code, "button: " + in.error().message);
    }
    return hal::panel::Button::start(std::move(*in), config, std::move(on_press));
#else
    (void)config;
    (void)on_press;
    return no_gpio("button", chip, line);
#endif
}

Result<std::unique_ptr<hal::panel::StatusLed>> open_status_led(const std::string& chip,
                                                               const std::string& line,
                                                               bool active_low) {
#if SKINCAP_HAVE_GPIOD
    // Requested at the unlit level: lit = high unless active_low.
    auto out = hal::gpiod::open_output_line(chip, line, "skincapd-led", /*idle_high=*/active_low);
    if (!out) {
        return make_error(out.error().code, "status led: " + out.error().message);
    }
    return hal::panel::StatusLed::start(std::move(*out), active_low);
#else
    (void)active_low;
    return no_gpio("status led", chip, line);
#endif
}

Result<Panel> open_panel(const DaemonConfig& cfg, std::function<void(hal::panel::Press)> on_press) {
    hal::panel::ButtonConfig bc;
    bc.active_low = cfg.panel.button_active_low;
    bc.long_press_ns = int64_t(cfg.panel.long_press_ms) * 1'000'000;
    Result<std::unique_ptr<hal::panel::Button>> b = make_error(Errc::internal, "");
    Result<std::unique_ptr<hal::panel::StatusLed>> l = make_error(Errc::internal, "");
    if (cfg.backend == Backend::hardware) {
        // Real lines (hal/gpiod); not_supported on a build without libgpiod.
        b = open_button(cfg.panel.chip, std::to_string(cfg.panel.button_line), bc,
                        std::move(on_press));
        l = open_status_led(cfg.panel.chip, std::to_string(cfg.panel.led_line),
                            cfg.panel.led_active_low);
    } else {
        b = hal::panel::Button::start(std::make_unique<hal::sim::ScriptedInputLine>("sim-button"),
                                      bc, std::move(on_press));
        l = hal::panel::StatusLed::start(std::make_unique<hal::sim::RecordingLine>(4096, "sim-led"),
                                         cfg.panel.led_active_low);
    }
    if (!b)
        return b.error();
    if (!l)
        return l.error();
    return Panel{std::move(*b), std::move(*l)};
}

}  // namespace skincap::firmware
