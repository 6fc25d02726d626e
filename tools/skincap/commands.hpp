// SPDX-License-Identifier: Apache-2.0
// Each subcommand of `skincap` registers itself on the app and returns the function that runs it.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace skincap::tools {

// Runs after parsing; returns the process exit code.
using Runner = std::function<int()>;

struct Command {
    CLI::App* app = nullptr;
    Runner run;
    int usage_exit = 0;  // non-zero: the exit code of a command line error in this subcommand
};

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
