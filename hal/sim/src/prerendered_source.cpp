// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/prerendered_source.hpp"

namespace skincap::hal::sim {

PrerenderedSource::PrerenderedSource(const core::SuitScene& scene, uint32_t n, double rate_hz,
                                     uint32_t exposure_us,
                                     const std::function<void(uint32_t, uint32_t)>& progress) {
    n = std::max<uint32_t>(n, 2);
    times_ns_.resize(n);
    truth_.resize(n);
    for (int v = 0; v < 2; ++v)
        frames_[v].resize(n);
    for (uint32_t k = 0; k < n; ++k) {
        times_ns_[k] = int64_t(double(k) * 1e9 / rate_hz) + int64_t(exposure_us) * 500;
        for (int v = 0; v < 2; ++v)
            scene.render(v, times_ns_[k], k, frames_[v][k]);
        truth_[k] = scene.ground_truth(times_ns_[k]);
        if (progress)
            progress(k + 1, n);
    }
}

uint32_t PrerenderedSource::frame_of(uint64_t pulse_index) const {
    const uint64_t n = frames_[0].size(), period = 2 * (n - 1);
    const uint64_t k = pulse_index % period;
    return uint32_t(k < n ? k : period - k);
}

void PrerenderedSource::render(int view, int64_t /*t_ns*/, uint64_t frame_index, cv::Mat& out) {
    const cv::Mat& src = frames_[view == 0 ? 0 : 1][frame_of(frame_index)];
    if (out.size() == src.size() && out.type() == src.type())
        src.copyTo(out);  // in place: the camera's buffer
}

}  // namespace skincap::hal::sim
