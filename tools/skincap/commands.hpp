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
};

// One line per subcommand; each lives in cmd_<name>.cpp.
// (Filled in as subcommands land.)

}  // namespace skincap::tools
