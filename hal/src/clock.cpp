// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/clock.hpp"

#include <chrono>
#include <thread>

namespace skincap::hal {

int64_t SystemClock::now_ns() const {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

void SystemClock::sleep_until_ns(int64_t t_ns) {
    std::this_thread::sleep_until(
        std::chrono::steady_clock::time_point(std::chrono::nanoseconds(t_ns)));
}

}  // namespace skincap::hal
