// SPDX-License-Identifier: Apache-2.0
// The synthetic stereo rig of the core tests and benchmarks: 1456x1088, 150 mm baseline, distorted
// lenses, the right camera toed in. Header-only, shared by tests/core and bench/.
#pragma once

#include <opencv2/calib3d.hpp>

#include "skincap/core/base/calibration.hpp"

namespace skincap::test {

inline core::StereoCalibration test_rig() {
    core::StereoCalibration c;
    c.image_size = {1456, 1088};
    c.M1 = cv::Matx33d(2400, 0, 728, 0, 2400, 544, 0, 0, 1);
    c.M2 = cv::Matx33d(2410, 0, 720, 0, 2405, 550, 0, 0, 1);
    c.D1 = (cv::Mat_<double>(1, 5) << -0.08, 0.05, 0.0005, -0.0003, 0.0);
    c.D2 = (cv::Mat_<double>(1, 5) << -0.07, 0.04, -0.0004, 0.0002, 0.0);
    cv::Mat R;
    cv::Rodrigues(cv::Vec3d(0.01, -0.15, 0.005), R);
    c.R = cv::Matx33d(R);
    c.T_mm = cv::Vec3d(-150, 2, 10);
    return c;
}

}  // namespace skincap::test
