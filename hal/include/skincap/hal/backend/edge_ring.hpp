// SPDX-License-Identifier: Apache-2.0
// For trigger backends (sim, line): the edges a backend has seen and wait_edge() has not yet
// returned. A fixed ring (no allocation per edge), the newest refused when full (counted by the
// backend as lost). Not thread-safe: the backend holds its mutex around it.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "skincap/hal/trigger.hpp"

namespace skincap::hal {

class EdgeRing {
  public:
    explicit EdgeRing(size_t capacity) : edges_(capacity < 1 ? 1 : capacity) {}
    bool push(const TriggerEdge& e) {
        if (n_ == edges_.size())
            return false;
        edges_[(head_ + n_) % edges_.size()] = e;
        ++n_;
        return true;
    }
    std::optional<TriggerEdge> pop() {
        if (n_ == 0)
            return std::nullopt;
        const TriggerEdge e = edges_[head_];
        head_ = (head_ + 1) % edges_.size();
        --n_;
        return e;
    }
    bool empty() const { return n_ == 0; }
    void clear() { head_ = n_ = 0; }

  private:
    std::vector<TriggerEdge> edges_;
    size_t head_ = 0, n_ = 0;
};

}  // namespace skincap::hal
