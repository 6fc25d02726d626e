// SPDX-License-Identifier: Apache-2.0
// Each subcommand of `skincap` registers itself on the app and returns the function that runs it.
#pragma once

#include <cmath>
#include <cstdlib>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace skincap::tools {

// Runs after parsing; returns the process exit code.
using Runner = std::function<int()>;

struct Command {
    CLI::App* app = nullptr;
    Runner run;
    int usage_exit = 0;  // non-zero: the exit code of a command line error in this subcommand
};

// A number above (or, with or_equal, at least) zero. CLI11's PositiveNumber and NonNegativeNumber
// print the upper bound, DBL_MAX, written out in full when they refuse a value; this says it
// plainly: "--square: must be a number > 0 [mm], got '0'". unit: e.g. " [mm]", or "".
inline CLI::Validator number_above_zero(bool or_equal, const std::string& unit) {
    return CLI::Validator(
        [or_equal, unit](std::string& v) {
            char* end = nullptr;
            const double x = std::strtod(v.c_str(), &end);
            const bool ok = end != v.c_str() && *end == '\0' && std::isfinite(x) &&
                            (or_equal ? x >= 0.0 : x > 0.0);
            return ok ? std::string()
                      : std::string("must be a number ") + (or_equal ? ">= 0" : "> 0") + unit +
                            ", got '" + v + "'";
        },
        or_equal ? "NUMBER >= 0" : "NUMBER > 0", or_equal ? "non-negative" : "positive");
}

// One line per subcommand; each lives in cmd_<name>.cpp.
Command register_calibrate(CLI::App& app);
Command register_ctl(CLI::App& app);
Command register_export(CLI::App& app);
Command register_reconstruct(CLI::App& app);
Command register_recv(CLI::App& app);
Command register_score(CLI::App& app);
Command register_sim(CLI::App& app);
Command register_stream(CLI::App& app);

}  // namespace skincap::tools
