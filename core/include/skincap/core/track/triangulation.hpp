// SPDX-License-Identifier: Apache-2.0
// N-view triangulation by DLT (paper section 6): the 3D point that best fits the projection rays of
// its image points in N calibrated views, solved by SVD. Written for N views; the box has two.
#pragma once

#include <cstddef>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"

namespace skincap::core {

// A view's normalised projection matrix [R | t] (t in mm): maps left-camera coordinates to the
// view's camera coordinates. Image points given to triangulate() are undistorted and normalised
// (x/z, y/z).
struct NormalizedView {
    cv::Matx34d P;
};

NormalizedView normalized_view(const StereoCalibration& calib, int view);

// Triangulates one point from n >= 2 views. Returns false when the rays are degenerate (parallel or
// the point would lie behind a camera). out_mm is in the left-camera frame.
bool triangulate_dlt(const NormalizedView* views, const cv::Point2d* normalized_pts, size_t n,
                     cv::Point3d& out_mm);

// Pixel [px, distorted] to normalised undistorted coordinates for one view, in place.
void normalize_points(const StereoCalibration& calib, int view, std::vector<cv::Point2d>& pts);

}  // namespace skincap::core
