// SPDX-License-Identifier: Apache-2.0
// The simulated trigger GPIO line: the sim trigger drives it, sim cameras listen to it. Listeners
// run on the driving thread, in subscription order, before fire() returns.
#pragma once

#include <cstdint>
#include <functional>
#include <mutex>
#include <vector>

namespace skincap::hal::sim {

struct SimPulse {
    uint64_t index = 0;    // pulses on this line since it was made (ground truth, seeds renders)
    int64_t rise_ns = 0;   // rising edge [ns, the sim's Clock]
    int64_t width_ns = 0;  // high time
};

class SimLine {
  public:
    using Listener = std::function<void(const SimPulse&)>;

    // Returns a token for unsubscribe(). Listeners must not (un)subscribe from inside a callback.
    int subscribe(Listener listener);
    // Once it returns, the listener is not running and will not run again.
    void unsubscribe(int token);
    // Drives one pulse: index is assigned here.
    SimPulse fire(int64_t rise_ns, int64_t width_ns);
    uint64_t pulses() const;

  private:
    mutable std::mutex mu_;  // held while listeners run: unsubscribe waits for a pulse in flight
    std::vector<std::pair<int, Listener>> listeners_;
    int next_token_ = 1;
    uint64_t pulses_ = 0;
};

}  // namespace skincap::hal::sim
