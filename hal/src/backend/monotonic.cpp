// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/backend/monotonic.hpp"

#include <ctime>

namespace skincap::hal {

int64_t monotonic_ns() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace skincap::hal
