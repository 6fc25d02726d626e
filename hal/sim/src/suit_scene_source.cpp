// SPDX-License-Identifier: Apache-2.0
// Kept apart so that only code using the real scene links core's renderer.
#include "skincap/hal/sim/scene_source.hpp"

namespace skincap::hal::sim {

void SuitSceneSource::render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) {
    scene_.render(view, t_ns, frame_index, out);
}

}  // namespace skincap::hal::sim
