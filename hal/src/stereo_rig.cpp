// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/stereo_rig.hpp"

namespace skincap::hal {

Result<std::unique_ptr<StereoRig>> StereoRig::create(std::unique_ptr<Camera> left,
                                                     std::unique_ptr<Camera> right) {
    if (left == nullptr || right == nullptr) {
        return make_error(Errc::invalid_argument, "StereoRig: both cameras are required");
    }
    return std::unique_ptr<StereoRig>(new StereoRig(std::move(left), std::move(right)));
}

StereoRig::StereoRig(std::unique_ptr<Camera> left, std::unique_ptr<Camera> right)
    : cams_{std::move(left), std::move(right)} {}

Status StereoRig::configure(const CameraMode& mode) {
    for (auto& c : cams_) {
        if (auto st = c->configure(mode); !st) {
            return st;
        }
    }
    return {};
}

Status StereoRig::start() {
    if (auto st = cams_[0]->start(); !st) {
        return st;
    }
    if (auto st = cams_[1]->start(); !st) {
        (void)cams_[0]->stop();  // leave the rig as it was: both stopped
        return st;
    }
    return {};
}

Status StereoRig::stop() {
    Status first = cams_[0]->stop();
    Status second = cams_[1]->stop();
    return first ? second : first;
}

}  // namespace skincap::hal
