// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/gpiod/gpiod_trigger.hpp"

namespace skincap::hal::gpiod {

Result<std::unique_ptr<GpiodTrigger>> GpiodTrigger::open(const GpiodTriggerConfig& config) {
    if (config.output_line.empty() && config.input_line.empty()) {
        return make_error(Errc::invalid_argument,
                          config.id + ": neither output_line nor input_line is set");
    }
    std::unique_ptr<OutputLine> out;
    std::unique_ptr<InputLine> in;
    if (!config.output_line.empty()) {
        auto o =
            open_output_line(config.chip, config.output_line, config.consumer, config.active_low);
        if (!o) {
            return make_error(o.error().code, config.id + ": " + o.error().message);
        }
        out = std::move(*o);
    }
    if (!config.input_line.empty()) {
        auto i = open_input_line(config.chip, config.input_line, config.consumer,
                                 config.active_low ? Edges::falling : Edges::rising);
        if (!i) {
            return make_error(i.error().code, config.id + ": " + i.error().message);
        }
        in = std::move(*i);
    }
    return create(config, std::move(out), std::move(in));
}

Result<std::unique_ptr<GpiodTrigger>> GpiodTrigger::create(const GpiodTriggerConfig& config,
                                                           std::unique_ptr<OutputLine> output,
                                                           std::unique_ptr<InputLine> input) {
    if (auto st = check(config, output.get(), input.get()); !st) {
        return st.error();
    }
    return std::unique_ptr<GpiodTrigger>(
        new GpiodTrigger(config, std::move(output), std::move(input)));
}

}  // namespace skincap::hal::gpiod
