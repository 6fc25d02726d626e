// SPDX-License-Identifier: Apache-2.0
// Filling holes (paper 6.4): vertices hidden in both views get a position interpolated from the
// lattice around them, and become state 2 (VertexState::interpolated). Three methods:
//   si   simple interpolation along the grid lines: a relaxation over the hole, the known vertices
//        fixed, to the least bending (second differences along u and v lines); frame t only
//   atd  average neighbours' displacement between t-1 and t, added to the vertex's t-1 position
//   tti  the vertex's t-1 offset from each neighbour, turned by the local surface rotation between
//        t-1 and t (each neighbour's grid-edge frame at t-1 and at t; the neighbours' rotations
//        averaged), added to the neighbour's t position, averaged (local invariance between two
//        steps: exact for a rigid motion, where atd is exact only for a translation)
// atd and tti fill large holes ring by ring from their edge inwards, each ring using only the
// known vertices and the rings before it.
// A source whose offset to the hidden vertex at t-1 is longer than twice the mean measured edge is
// left out (the two t-1 positions are of different times: a vertex long hidden beside one that
// just joined across a closed sleeve's seam); with no source left, the grid lines through the
// vertex's known neighbours are continued one step, as si begins.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

enum class FillMethod { si, atd, tti };
constexpr int kFillMethodCount = 3;

const char* fill_method_name(FillMethod m);                       // "si", "atd", "tti"
Result<FillMethod> fill_method_from_name(std::string_view name);  // the inverse; an error names it

// Reusable working memory: after the first frame of a given size, fill() allocates nothing (it
// runs every frame).
class HoleFiller {
  public:
    // prev_mm: positions at t-1, valid where prev_known (1 measured, 2 itself a fill at t-1: tti
    // then uses it as an offset but builds no rotation from it, since a fill's error would turn the
    // hole); cur_mm: positions at t, valid where cur_known (1 measured, 2 estimated, e.g. from
    // one view: a source position, but no rotation either, for the same reason). Writes a position
    // into cur_mm for every !cur_known vertex connected to a known one through the 4-neighbours,
    // and marks it in filled (resized to the vertex count; 1 = filled). Vertices with no known
    // vertex in their connected hole stay as they were, unmarked (state 3 for the caller). atd and
    // tti need the vertex's t-1 position: a hidden vertex without one gets the mean of its
    // available neighbours. Returns how many were filled; an error (and cur_mm untouched) if a size
    // or a neighbour index is wrong.
    Result<size_t> fill(const MeshTopology& topo, FillMethod method,
                        const std::vector<cv::Point3f>& prev_mm,
                        const std::vector<uint8_t>& prev_known, std::vector<cv::Point3f>& cur_mm,
                        const std::vector<uint8_t>& cur_known, std::vector<uint8_t>& filled);

    // si's relaxation: stops when no vertex moves more than this [mm], or after max_sweeps.
    double si_tolerance_mm = 1e-3;
    int si_max_sweeps = 500;

  private:
    std::vector<int32_t> ring_;         // per vertex: 0 known, k >= 1 its ring, -1 not reached
    std::vector<int32_t> order_;        // hole vertices, ring by ring
    std::vector<size_t> ring_start_;    // where each ring begins in order_ (and one past the end)
    std::vector<uint8_t> avail_;        // position at t known or already filled
    std::vector<uint8_t> rot_state_;    // tti: 0 not computed, 1 valid, 2 degenerate
    std::vector<Eigen::Matrix3d> rot_;  // tti: local rotation t-1 -> t
};

// The same with a workspace of its own (allocates on every call).
Result<size_t> fill_holes(const MeshTopology& topo, FillMethod method,
                          const std::vector<cv::Point3f>& prev_mm,
                          const std::vector<uint8_t>& prev_known, std::vector<cv::Point3f>& cur_mm,
                          const std::vector<uint8_t>& cur_known, std::vector<uint8_t>& filled);

}  // namespace skincap::core
