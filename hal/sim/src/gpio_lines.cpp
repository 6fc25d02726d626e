// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/gpio_lines.hpp"

#include <chrono>

#include "skincap/hal/backend/monotonic.hpp"

namespace skincap::hal::sim {

RecordingLine::RecordingLine(size_t capacity, std::string name) : name_(std::move(name)) {
    changes_.reserve(capacity);
}

Status RecordingLine::set(bool high) {
    const int64_t t = monotonic_ns();  // what a real line's ioctl would be closest to
    std::lock_guard lock(mu_);
    level_ = high;
    if (changes_.size() == changes_.capacity()) {
        ++overflow_;  // never reallocate on the pulse thread
    } else {
        changes_.push_back(Change{t, high});
    }
    return {};
}

std::vector<RecordingLine::Change> RecordingLine::changes() const {
    std::lock_guard lock(mu_);
    return changes_;
}

uint64_t RecordingLine::overflow() const {
    std::lock_guard lock(mu_);
    return overflow_;
}

bool RecordingLine::level() const {
    std::lock_guard lock(mu_);
    return level_;
}

Result<LineEvent> ScriptedInputLine::wait_event(int64_t timeout_ns) {
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, std::chrono::nanoseconds(timeout_ns), [&] { return !events_.empty(); });
    if (events_.empty()) {
        return make_error(Errc::timeout, name_ + ": no edge");
    }
    const LineEvent e = events_.front();
    events_.erase(events_.begin());
    return e;
}

void ScriptedInputLine::push(const LineEvent& e) {
    {
        std::lock_guard lock(mu_);
        events_.push_back(e);
    }
    cv_.notify_one();
}

}  // namespace skincap::hal::sim
