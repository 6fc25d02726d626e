// SPDX-License-Identifier: Apache-2.0
// Sliding-window minimum of receive - transmit (clock_offset.hpp).
#include "skincap/net/udp/clock_offset.hpp"

namespace skincap::net {

void ClockOffsetEstimator::add(int64_t transmit_ns, int64_t receive_ns) {
    const int64_t diff = receive_ns - transmit_ns;
    // A sample at least as large as a later one can never be the minimum again.
    while (!window_.empty() && window_.back().diff_ns >= diff)
        window_.pop_back();
    window_.push_back({receive_ns, diff});
    // Keep the newest sample even if the clock went backwards: the window is never empty after
    // add().
    while (window_.size() > 1 && window_.front().receive_ns < receive_ns - window_ns_)
        window_.pop_front();
}

std::optional<int64_t> ClockOffsetEstimator::offset_ns() const {
    if (window_.empty())
        return std::nullopt;
    return window_.front().diff_ns;
}

std::optional<int64_t> ClockOffsetEstimator::latency_ns(int64_t capture_ns,
                                                        int64_t receive_ns) const {
    const auto off = offset_ns();
    if (!off)
        return std::nullopt;
    return receive_ns - capture_ns - *off;
}

}  // namespace skincap::net
