// Runs the built `skincap` program for end-to-end tests of its subcommands.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <string>

namespace skincap::test {

struct ProgramRun {
    int exit_code = -1;
    std::string output;  // stdout and stderr
};

// Runs `skincap ARGS` through the shell (ARGS quoted by the caller).
inline ProgramRun run_skincap(const std::string& args) {
    const std::string cmd = std::string("'") + SKINCAP_BIN + "' " + args + " 2>&1";
    ProgramRun run;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (p == nullptr)
        return run;
    char buf[4096];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0)
        run.output.append(buf, n);
    const int status = ::pclose(p);
    run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return run;
}

inline std::string quoted(const std::filesystem::path& p) {
    return "'" + p.string() + "'";
}

}  // namespace skincap::test
