// SPDX-License-Identifier: Apache-2.0
// Skeleton joints from the tracked surface (paper section 6.6): a rig's joints resolved to lattice
// corners of the rest pose, and per frame each joint's position and orientation frame from its
// lattice neighbours, with the state of the worst corner used.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/anim/rig.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

// A joint tied to its corner and the neighbours that orient it (indices into the topology).
struct JointCorners {
    std::string name;
    int parent = -1;  // index into the joint list
    uint32_t vertex = 0;
    cv::Point2i uv{0, 0};
    // Ends of the two tangents: u from u_minus to u_plus, v from v_minus to v_plus. Where a
    // neighbour is missing the corner itself stands in (a one-sided difference).
    uint32_t u_minus = 0, u_plus = 0, v_minus = 0, v_plus = 0;
};

// Ties each rig joint to a corner of `topo` (the rest pose's topology): by grid coordinates, or the
// corner whose rest_left_px (per vertex, frame 0's left image) is nearest the joint's pixel
// (`rest_left_px` may be empty if no joint names a pixel). Errors name `rig_file` and the joint: a
// corner not in the lattice, a pixel without rest-pose projections, a corner without a neighbour
// along u or along v.
Result<std::vector<JointCorners>> resolve_joints(const Rig& rig, const MeshTopology& topo,
                                                 const std::vector<cv::Point2f>& rest_left_px,
                                                 const std::string& rig_file);

struct JointPose {
    cv::Point3d pos_mm;
    // Columns: x along the lattice's u direction, z the surface normal (u x v), y = z x x; a
    // right-handed rotation in the frame of pos_mm.
    cv::Matx33d frame = cv::Matx33d::eye();
    VertexState state = VertexState::triangulated;  // worst of the corners used
};

// The joints' poses in one frame (pos_mm/state per vertex of a topology containing the rest one).
std::vector<JointPose> compute_joints(const std::vector<JointCorners>& joints,
                                      const std::vector<cv::Point3f>& pos_mm,
                                      const std::vector<VertexState>& state);

}  // namespace skincap::core
