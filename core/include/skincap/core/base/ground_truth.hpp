// SPDX-License-Identifier: Apache-2.0
// One suit corner's true state in a simulated frame: the gt/NNNNNN.csv record of a take.
#pragma once

#include <limits>

#include <opencv2/core.hpp>

namespace skincap::core {

struct GroundTruthCorner {
    int u = 0, v = 0;    // integer grid coordinates on the fabric
    cv::Point3d pos_mm;  // position in the left-camera frame [mm]
    bool vis_left = false,
         vis_right = false;  // visible: in image; it and its four squares around it facing the
                             // camera, not occluded (SuitScene::ground_truth)
    // Viewing angle per view [deg]: between the surface's outward normal and the line of sight to
    // that camera (0 facing it, 90 grazing, beyond: facing away). NaN when unknown (a take written
    // before the column existed).
    double angle_deg[2] = {std::numeric_limits<double>::quiet_NaN(),
                           std::numeric_limits<double>::quiet_NaN()};
    // Seen by the geometry alone, whatever a detector makes of it: inside the image, facing the
    // camera within 75 degrees, hidden neither by the body nor by an occluder. The coverage the
    // scorer asks of a tracker is over these, not over vis_* (which follow what a ring detector
    // can see). A take without the columns reads them as vis_*.
    bool seen[2] = {false, false};
};

// The viewing angle within which a corner counts as seen (GroundTruthCorner::seen) [deg].
inline constexpr double kSeenMaxAngleDeg = 75.0;

}  // namespace skincap::core
