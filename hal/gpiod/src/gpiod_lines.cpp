// SPDX-License-Identifier: Apache-2.0
// libgpiod v1 (Debian 12: 1.6) lines. Only this file includes gpiod.h.
#include <gpiod.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>

#include "skincap/hal/gpiod/gpiod_lines.hpp"

namespace skincap::hal::gpiod {
namespace {

std::string present_chips() {
    std::string out;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
        const std::string n = e.path().filename().string();
        if (n.rfind("gpiochip", 0) == 0) {
            out += (out.empty() ? "" : ", ") + n;
        }
    }
    return out.empty() ? "none" : out;
}

bool is_offset(const std::string& s) {
    return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
}

// Owns the chip and the requested line; releasing the chip releases the line.
struct Handle {
    gpiod_chip* chip = nullptr;
    gpiod_line* line = nullptr;
    std::string name;  // "gpiochip0:17"
    Handle() = default;
    Handle(Handle&& o) noexcept : chip(o.chip), line(o.line), name(std::move(o.name)) {
        o.chip = nullptr;
        o.line = nullptr;
    }
    Handle(const Handle&) = delete;
    Handle& operator=(const Handle&) = delete;
    Handle& operator=(Handle&&) = delete;
    ~Handle() {
        if (line != nullptr) {
            gpiod_line_release(line);
        }
        if (chip != nullptr) {
            gpiod_chip_close(chip);
        }
    }
};

Result<Handle> find_line(const std::string& chip, const std::string& line) {
    Handle h;
    h.name = chip + ":" + line;
    if (line.empty()) {
        return make_error(Errc::invalid_argument, "gpio: no line given on chip '" + chip + "'");
    }
    h.chip = gpiod_chip_open_lookup(chip.c_str());
    if (h.chip == nullptr) {
        const int err = errno;
        return make_error(Errc::not_found, "gpio chip '" + chip + "' (for line '" + line +
                                               "') not found: " + std::strerror(err) +
                                               "; gpio chips present: " + present_chips());
    }
    if (is_offset(line)) {
        const unsigned long offset = std::strtoul(line.c_str(), nullptr, 10);
        const unsigned n = gpiod_chip_num_lines(h.chip);
        if (offset >= n) {
            return make_error(Errc::not_found, "gpio line " + line + " not found on chip '" + chip +
                                                   "' (" + gpiod_chip_name(h.chip) + ", " +
                                                   std::to_string(n) + " lines)");
        }
        h.line = gpiod_chip_get_line(h.chip, static_cast<unsigned>(offset));
    } else {
        h.line = gpiod_chip_find_line(h.chip, line.c_str());
    }
    if (h.line == nullptr) {
        const int err = errno;
        return make_error(Errc::not_found, "gpio line '" + line + "' not found on chip '" + chip +
                                               "': " + std::strerror(err));
    }
    return h;
}

Error request_error(const Handle& h, const char* what) {
    const int err = errno;
    return make_error(
        err == EBUSY ? Errc::unavailable : Errc::io_error,
        "gpio " + h.name + ": cannot request it as " + what + ": " + std::strerror(err));
}

class GpiodOutputLine final : public OutputLine {
  public:
    explicit GpiodOutputLine(Handle h) : h_(std::move(h)) {}
    const std::string& name() const override { return h_.name; }
    Status set(bool high) override {
        if (gpiod_line_set_value(h_.line, high ? 1 : 0) != 0) {
            return make_error(Errc::io_error, "gpio " + h_.name + ": set failed");
        }
        return {};
    }

  private:
    Handle h_;
};

class GpiodInputLine final : public InputLine {
  public:
    explicit GpiodInputLine(Handle h) : h_(std::move(h)) {}
    const std::string& name() const override { return h_.name; }
    Result<LineEvent> wait_event(int64_t timeout_ns) override {
        const timespec ts{static_cast<time_t>(timeout_ns / 1'000'000'000),
                          static_cast<long>(timeout_ns % 1'000'000'000)};
        const int r = gpiod_line_event_wait(h_.line, &ts);
        if (r == 0) {
            return make_error(Errc::timeout, "gpio " + h_.name + ": no edge");
        }
        gpiod_line_event ev{};
        if (r < 0 || gpiod_line_event_read(h_.line, &ev) != 0) {
            return make_error(Errc::io_error,
                              "gpio " + h_.name + ": event read failed: " + std::strerror(errno));
        }
        // The v1 uAPI stamps events with CLOCK_MONOTONIC since Linux 5.7.
        return LineEvent{int64_t{ev.ts.tv_sec} * 1'000'000'000 + ev.ts.tv_nsec,
                         ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE};
    }

  private:
    Handle h_;
};

}  // namespace

Result<std::unique_ptr<OutputLine>> open_output_line(const std::string& chip,
                                                     const std::string& line,
                                                     const std::string& consumer, bool idle_high) {
    auto h = find_line(chip, line);
    if (!h) {
        return h.error();
    }
    if (gpiod_line_request_output(h->line, consumer.c_str(), idle_high ? 1 : 0) != 0) {
        return request_error(*h, "output");
    }
    return std::unique_ptr<OutputLine>(new GpiodOutputLine(std::move(*h)));
}

Result<std::unique_ptr<InputLine>> open_input_line(const std::string& chip, const std::string& line,
                                                   const std::string& consumer, Edges edges) {
    auto h = find_line(chip, line);
    if (!h) {
        return h.error();
    }
    const int r = edges == Edges::rising
                      ? gpiod_line_request_rising_edge_events(h->line, consumer.c_str())
                  : edges == Edges::falling
                      ? gpiod_line_request_falling_edge_events(h->line, consumer.c_str())
                      : gpiod_line_request_both_edges_events(h->line, consumer.c_str());
    if (r != 0) {
        return request_error(*h, "edge input");
    }
    return std::unique_ptr<InputLine>(new GpiodInputLine(std::move(*h)));
}

}  // namespace skincap::hal::gpiod
