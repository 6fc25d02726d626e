// SPDX-License-Identifier: Apache-2.0
// Box-to-workstation clock offset, so that latency figures mean something although the box stamps
// on its own clock (CLOCK_MONOTONIC of the box) and the workstation on another.
//
// Every datagram carries its transmit time on the box clock (stamped right before send); the
// receiver stamps its arrival on the workstation clock. receive - transmit = offset + path delay,
// and the path delay is never negative, so the minimum over a window is the offset plus the
// smallest path delay seen (the NTP-style "minimum filter").
//   latency = receive - capture - offset
// Limits (documented, not hidden):
//  - the estimate includes the fastest datagram's one-way delay (tens of microseconds on a LAN, a
//    few on loopback): latencies read that much low; it is no absolute clock synchronisation;
//  - clock drift (tens of ppm between crystals) moves the offset by that much per second; the
//    sliding window (default 10 s) follows it, at the cost of a noisier minimum;
//  - a restarted box (a new stream, its clock reset) needs reset(): the old minimum would be
//    wrong for the new clock until it left the window;
//  - until the first sample there is no offset, and no latency.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>

namespace skincap::net {

class ClockOffsetEstimator {
  public:
    // window_ns: samples older than this (by receive time) stop counting.
    explicit ClockOffsetEstimator(int64_t window_ns = 10'000'000'000) : window_ns_(window_ns) {}

    // One datagram: transmit_ns on the box clock, receive_ns on the workstation clock.
    void add(int64_t transmit_ns, int64_t receive_ns);

    // The current estimate (workstation clock - box clock, plus the minimum path delay).
    std::optional<int64_t> offset_ns() const;

    // receive - capture - offset, or nothing before the first sample.
    std::optional<int64_t> latency_ns(int64_t capture_ns, int64_t receive_ns) const;

    void reset() { window_.clear(); }
    size_t samples_in_window() const { return window_.size(); }

  private:
    struct Sample {
        int64_t receive_ns;
        int64_t diff_ns;  // receive - transmit
    };
    int64_t window_ns_;
    // Monotonic queue: diff_ns strictly increasing from front to back, so the front is the
    // minimum of the window (O(1) amortised per sample).
    std::deque<Sample> window_;
};

}  // namespace skincap::net
