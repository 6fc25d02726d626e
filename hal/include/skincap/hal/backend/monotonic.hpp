// SPDX-License-Identifier: Apache-2.0
// For backends on real time: CLOCK_MONOTONIC, the clock the kernel stamps gpio line events with
// and the one SystemClock reads.
#pragma once

#include <cstdint>

namespace skincap::hal {

// CLOCK_MONOTONIC now [ns].
int64_t monotonic_ns();

}  // namespace skincap::hal
