// SPDX-License-Identifier: Apache-2.0
// Pictures for people: a view's image with the tracked corners coloured by state and the lattice
// edges, as in the paper's figures 1, 2, 5 and 6.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/mesh.hpp"

namespace skincap::core {

// BGR colour of a vertex state: 0 green, 1 yellow, 2 cyan, 3 red.
cv::Scalar state_colour(VertexState s);

// Draws onto a BGR copy of gray8: lattice edges between corners found in this view, each corner as
// a dot in its state's colour (a ring where the corner was not found in this view), and, with
// labels, each corner's (u,v) so that a user can name corners in a rig file.
void draw_overlay(const cv::Mat& gray8, const MeshTopology& topo,
                  const std::vector<cv::Point2f>& px, const std::vector<uint8_t>& found,
                  const std::vector<VertexState>& state, bool labels, cv::Mat& bgr);

}  // namespace skincap::core
