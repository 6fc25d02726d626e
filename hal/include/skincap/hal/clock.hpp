// SPDX-License-Identifier: Apache-2.0
// Time source of the box: monotonic nanoseconds. Every hal timestamp (sensor, trigger edge) is on
// the clock its backend was given, so sim backends on a SimClock run in virtual time.
#pragma once

#include <cstdint>

namespace skincap::hal {

class Clock {
  public:
    virtual ~Clock() = default;
    virtual int64_t now_ns() const = 0;
    // Returns once now_ns() >= t_ns (at once if that is already so).
    virtual void sleep_until_ns(int64_t t_ns) = 0;
};

// CLOCK_MONOTONIC (std::chrono::steady_clock): the clock V4L2/libcamera sensor timestamps and gpiod
// line events use by default, so live timestamps compare without conversion.
class SystemClock final : public Clock {
  public:
    int64_t now_ns() const override;
    void sleep_until_ns(int64_t t_ns) override;
};

}  // namespace skincap::hal
