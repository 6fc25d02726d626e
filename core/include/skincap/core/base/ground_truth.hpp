// SPDX-License-Identifier: Apache-2.0
// One suit corner's true state in a simulated frame: the gt/NNNNNN.csv record of a take.
#pragma once

#include <opencv2/core.hpp>

namespace skincap::core {

struct GroundTruthCorner {
    int u = 0, v = 0;    // integer grid coordinates on the fabric
    cv::Point3d pos_mm;  // position in the left-camera frame [mm]
    bool vis_left = false,
         vis_right = false;  // visible: in image; it and its four squares around it facing the
                             // camera, not occluded (SuitScene::ground_truth)
};

}  // namespace skincap::core
