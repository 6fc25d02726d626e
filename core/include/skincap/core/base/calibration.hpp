// SPDX-License-Identifier: Apache-2.0
// The stereo rig's calibration, in the names OpenCV's stereo_calib sample writes (calib.yml of a
// take). Left camera frame is the world frame; all lengths in millimetres.
#pragma once

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

struct StereoCalibration {
    cv::Size image_size;  // [px] both cameras
    cv::Matx33d M1, M2;   // intrinsics of left (1) and right (2) camera [px]
    cv::Mat D1, D2;  // distortion coefficients, 1xN CV_64F, OpenCV's model (N = 4, 5, 8, 12, 14)
    cv::Matx33d R;   // rotation left-camera -> right-camera coordinates
    cv::Vec3d T_mm;  // translation left-camera -> right-camera coordinates [mm]

    // Pose of view 0 (left) or 1 (right) relative to the left camera: x_view = R_v x_left + t_v.
    cv::Matx33d rotation(int view) const { return view == 0 ? cv::Matx33d::eye() : R; }
    cv::Vec3d translation_mm(int view) const { return view == 0 ? cv::Vec3d(0, 0, 0) : T_mm; }
    const cv::Matx33d& intrinsics(int view) const { return view == 0 ? M1 : M2; }
    const cv::Mat& distortion(int view) const { return view == 0 ? D1 : D2; }
};

// Projects points given in the left-camera frame [mm] into view 0 or 1 with distortion [px].
void project_points(const StereoCalibration& calib, int view,
                    const std::vector<cv::Point3d>& pts_mm, std::vector<cv::Point2d>& out_px);

}  // namespace skincap::core
