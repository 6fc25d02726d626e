// SPDX-License-Identifier: Apache-2.0
// Runs the built `skincap` program for end-to-end tests of its subcommands.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <regex>
#include <string>
#include <thread>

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

// PROGRAM ARGS (through the shell) in the background, its output read by a thread; tells the port
// `skincap recv` bound when it prints its "listening on" line.
class Background {
  public:
    Background(const std::string& program, const std::string& args) {
        int fds[2];
        if (::pipe(fds) != 0)
            return;
        pid_ = ::fork();
        if (pid_ == 0) {
            ::dup2(fds[1], 1);
            ::dup2(fds[1], 2);
            ::close(fds[0]);
            ::close(fds[1]);
            const std::string cmd = "exec '" + program + "' " + args;
            ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
            ::_exit(127);
        }
        ::close(fds[1]);
        reader_ = std::thread([this, fd = fds[0]] {
            char buf[4096];
            for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) {
                std::lock_guard<std::mutex> lock(m_);
                out_.append(buf, size_t(n));
                std::smatch mm;
                static const std::regex re("listening on 127\\.0\\.0\\.1:([0-9]+)");
                if (port_ == 0 && std::regex_search(out_, mm, re))
                    port_ = std::stoi(mm[1]);
            }
            ::close(fd);
        });
    }
    ~Background() {
        if (pid_ > 0 && exit_code_ == -2)
            wait(1);
        if (reader_.joinable())
            reader_.join();
    }
    // Waits for recv's "listening on" line; 0 if it never came.
    int port(int timeout_s = 30) {
        for (int i = 0; i < timeout_s * 100; ++i) {
            {
                std::lock_guard<std::mutex> lock(m_);
                if (port_ != 0)
                    return port_;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        return 0;
    }
    void signal(int sig) { ::kill(pid_, sig); }
    pid_t pid() const { return pid_; }
    // Exit code; kills the program if it has not ended within timeout_s (a hung run fails).
    int wait(int timeout_s = 60) {
        int status = 0;
        for (int i = 0; i < timeout_s * 100; ++i) {
            if (::waitpid(pid_, &status, WNOHANG) == pid_) {
                exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
                if (reader_.joinable())
                    reader_.join();
                return exit_code_;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
        exit_code_ = -1;
        if (reader_.joinable())
            reader_.join();
        return exit_code_;
    }
    std::string output() {
        std::lock_guard<std::mutex> lock(m_);
        return out_;
    }

  private:
    pid_t pid_ = -1;
    std::thread reader_;
    std::mutex m_;
    std::string out_;
    int port_ = 0;
    int exit_code_ = -2;
};

}  // namespace skincap::test
