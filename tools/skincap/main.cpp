// SPDX-License-Identifier: Apache-2.0
// `skincap`: the workstation command. Subcommands are registered from commands.hpp; exceptions end
// here as a message and a non-zero exit.
#include <cstdio>
#include <exception>
#include <vector>

#include <CLI/CLI.hpp>

#include "commands.hpp"

int main(int argc, char** argv) {
    CLI::App app{"skincap: stereo capture of skin motion with calibrated fabrics"};
    app.require_subcommand(1);
    app.set_version_flag("--version", SKINCAP_VERSION);

    std::vector<skincap::tools::Command> commands;
    commands.push_back(skincap::tools::register_calibrate(app));
    commands.push_back(skincap::tools::register_ctl(app));
    commands.push_back(skincap::tools::register_export(app));
    commands.push_back(skincap::tools::register_reconstruct(app));
    commands.push_back(skincap::tools::register_recv(app));
    commands.push_back(skincap::tools::register_score(app));
    commands.push_back(skincap::tools::register_sim(app));
    commands.push_back(skincap::tools::register_stream(app));

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int rc = app.exit(e);
        // Scripts tell bad usage apart from other failures where a subcommand says so (ctl: 2).
        for (const auto& c : commands)
            if (rc != 0 && c.usage_exit != 0 && argc > 1 && c.app->get_name() == argv[1])
                return c.usage_exit;
        return rc;
    }
    for (auto& c : commands) {
        if (c.app != nullptr && c.app->parsed()) {
            try {
                return c.run();
            } catch (const std::exception& e) {
                std::fprintf(stderr, "skincap %s: %s\n", c.app->get_name().c_str(), e.what());
                return 1;
            }
        }
    }
    return 2;
}
