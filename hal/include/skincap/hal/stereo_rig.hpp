// SPDX-License-Identifier: Apache-2.0
// Two cameras as a pair: the rig owns them and configures, starts and stops both together.
#pragma once

#include <memory>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/camera.hpp"

namespace skincap::hal {

class StereoRig {
  public:
    // invalid_argument if either camera is missing.
    static Result<std::unique_ptr<StereoRig>> create(std::unique_ptr<Camera> left,
                                                     std::unique_ptr<Camera> right);

    Camera& left() { return *cams_[0]; }
    Camera& right() { return *cams_[1]; }
    Camera& camera(int view) { return *cams_[view == 0 ? 0 : 1]; }  // 0 left, 1 right

    // The same mode on both: stereo needs matching sizes and exposures.
    Status configure(const CameraMode& mode);
    // Starts both; if the second fails the first is stopped again.
    Status start();
    // Stops both (both are always asked); returns the first error.
    Status stop();

  private:
    StereoRig(std::unique_ptr<Camera> left, std::unique_ptr<Camera> right);
    std::unique_ptr<Camera> cams_[2];
};

}  // namespace skincap::hal
