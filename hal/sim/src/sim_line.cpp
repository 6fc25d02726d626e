// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/sim_line.hpp"

#include <algorithm>

namespace skincap::hal::sim {

int SimLine::subscribe(Listener listener) {
    std::lock_guard lock(mu_);
    listeners_.emplace_back(next_token_, std::move(listener));
    return next_token_++;
}

void SimLine::unsubscribe(int token) {
    std::lock_guard lock(mu_);
    std::erase_if(listeners_, [&](const auto& l) { return l.first == token; });
}

SimPulse SimLine::fire(int64_t rise_ns, int64_t width_ns) {
    std::lock_guard lock(mu_);
    const SimPulse p{pulses_++, rise_ns, width_ns};
    for (auto& [token, listener] : listeners_) {
        listener(p);
    }
    return p;
}

uint64_t SimLine::pulses() const {
    std::lock_guard lock(mu_);
    return pulses_;
}

}  // namespace skincap::hal::sim
