// SPDX-License-Identifier: Apache-2.0
// Virtual time for deterministic tests and as-fast-as-possible simulation: sleeping jumps the
// clock forward instead of waiting, so a run does not depend on the machine's speed.
#pragma once

#include <atomic>
#include <cstdint>

#include "skincap/hal/clock.hpp"

namespace skincap::hal::sim {

class SimClock final : public Clock {
  public:
    explicit SimClock(int64_t start_ns = 0) : now_(start_ns) {}

    int64_t now_ns() const override { return now_.load(std::memory_order_acquire); }
    // Jumps to t_ns at once; never goes backwards.
    void sleep_until_ns(int64_t t_ns) override {
        int64_t cur = now_.load(std::memory_order_acquire);
        while (cur < t_ns && !now_.compare_exchange_weak(cur, t_ns, std::memory_order_acq_rel)) {
        }
    }
    void advance_ns(int64_t dt_ns) { now_.fetch_add(dt_ns < 0 ? 0 : dt_ns); }

  private:
    std::atomic<int64_t> now_;
};

}  // namespace skincap::hal::sim
