// SPDX-License-Identifier: Apache-2.0
// Progress of long work on the terminal: one line redrawn in place when stderr is a terminal, a
// line every tenth of the work otherwise (logs, CI), so nobody stares at a silent command.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace skincap::tools {

class Progress {
  public:
    Progress(std::string what, uint64_t total)
        : what_(std::move(what)),
          total_(total),
          tty_(::isatty(STDERR_FILENO) == 1),
          start_(std::chrono::steady_clock::now()) {}

    // done: items finished so far; extra: a short note appended to the line.
    void update(uint64_t done, const std::string& extra = {}) {
        const double s = seconds();
        const double rate = s > 0 ? double(done) / s : 0;
        const double eta = rate > 0 && total_ > done ? double(total_ - done) / rate : 0;
        if (tty_) {
            std::fprintf(stderr, "\r%s %llu/%llu  %.1f/s  ETA %.0f s  %s\033[K", what_.c_str(),
                         (unsigned long long)done, (unsigned long long)total_, rate, eta,
                         extra.c_str());
            std::fflush(stderr);
        } else if (total_ > 0 && (done * 10 / total_ > last_decile_ || done == total_)) {
            last_decile_ = done * 10 / total_;
            std::fprintf(stderr, "%s %llu/%llu (%.0f%%) %.1f/s %s\n", what_.c_str(),
                         (unsigned long long)done, (unsigned long long)total_,
                         100.0 * double(done) / double(total_), rate, extra.c_str());
        }
    }
    // Ends the redrawn line.
    void finish() {
        if (tty_)
            std::fprintf(stderr, "\n");
    }
    double seconds() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    }

  private:
    std::string what_;
    uint64_t total_;
    bool tty_;
    uint64_t last_decile_ = 0;
    std::chrono::steady_clock::time_point start_;
};

}  // namespace skincap::tools
