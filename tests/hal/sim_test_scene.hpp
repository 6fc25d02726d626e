// SPDX-License-Identifier: Apache-2.0
// A cheap scene for the sim tests: each image carries, in its first bytes, the pulse index it was
// rendered for and its view, so a test can tell from the pixels whether a pair is mis-paired.
#pragma once

#include <cstdint>
#include <cstring>
#include <mutex>
#include <vector>

#include "skincap/hal/sim/scene_source.hpp"

namespace skincap::hal::sim::testing {

class StampScene final : public SceneSource {
  public:
    struct Call {
        int view;
        int64_t t_ns;
        uint64_t index;
    };
    void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) override {
        out.setTo(static_cast<uint8_t>(frame_index % 200 + view));
        std::memcpy(out.data, &frame_index, sizeof frame_index);
        out.data[sizeof frame_index] = static_cast<uint8_t>(view);
        std::lock_guard lock(mu_);
        calls_.push_back({view, t_ns, frame_index});
    }
    std::vector<Call> calls() const {
        std::lock_guard lock(mu_);
        return calls_;
    }

  private:
    mutable std::mutex mu_;
    std::vector<Call> calls_;
};

inline uint64_t stamped_index(const cv::Mat& img) {
    uint64_t k = 0;
    std::memcpy(&k, img.data, sizeof k);
    return k;
}
inline int stamped_view(const cv::Mat& img) {
    return img.data[sizeof(uint64_t)];
}

}  // namespace skincap::hal::sim::testing
