// SPDX-License-Identifier: Apache-2.0
// Catmull-Clark subdivision of the quad cage (paper section 7.2: the reconstruction is the control
// polygon of a subdivision surface). Open surfaces use the usual boundary rules: boundary edges
// split at their midpoint, boundary vertices (1/8, 6/8, 1/8) along the boundary, corners (one face)
// kept, as OpenSubdiv's and Blender's defaults do for smooth boundaries with sharp corners.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace skincap::core {

struct QuadMesh {
    std::vector<cv::Point3d> pos;
    std::vector<cv::Point2d> uv;                 // per vertex (may be empty)
    std::vector<std::array<uint32_t, 4>> quads;  // counter-clockwise
};

// One or more Catmull-Clark steps. Vertex order of each step: the old vertices, then one per edge
// (edges in order of first appearance walking the quads), then one per face; each quad becomes
// four, corner i's quad listed 4q+i. UVs are interpolated bilinearly (face centre, edge midpoint).
// Vertices in no quad are kept and not moved.
QuadMesh catmull_clark(const QuadMesh& mesh, int levels = 1);

}  // namespace skincap::core
