// SPDX-License-Identifier: Apache-2.0
// Lattice building (paper section 6.1): links a view's checker corners into the fabric's
// 4-neighbour grid and gives each corner integer grid coordinates (u,v). The fabric may be partial,
// curved, stretched and holed; corners that do not fit the grid (off the fabric, clutter) are left
// out.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

// Why no lattice or rest model could be made from a pair, in Error::detail (build_lattice,
// rest_model_from_images): callers act on the kind, the message says the details.
enum class RestFailure : int {
    unknown = 0,             // anything else (bad arguments, the tracker refusing the model)
    no_fabric,               // too few corners detected, or none with a regular neighbourhood
    too_few_corners,         // corners seen, but too few of them link into a grid
    registration_ambiguous,  // two stereo offsets fit almost equally
    registration_failed,     // no stereo offset fits
};
inline RestFailure rest_failure(const Error& e) {
    return e.detail >= 1 && e.detail <= int(RestFailure::registration_failed)
               ? RestFailure(e.detail)
               : RestFailure::unknown;
}

struct LatticePoint {
    cv::Point2f pos_px;
    // Saddle polarity (+1/-1: which diagonal is dark), 0 if unknown. Edge neighbours on a checker
    // have opposite polarity, diagonal neighbours the same: this tells edges from diagonals even
    // where foreshortening makes a diagonal shorter than an edge.
    int8_t polarity = 0;
};

struct LatticeParams {
    float min_step_px = 5.f;        // neighbouring corners closer than this are not a checker [px]
    float max_step_px = 250.f;      // nor farther [px]
    float match_tolerance = 0.35f;  // a grid neighbour is searched within this fraction of a step
    size_t min_corners = 16;        // fewer linked corners: no fabric
};

struct Lattice {
    std::vector<cv::Point2i> uv;      // grid coordinates of the linked corners
    std::vector<int32_t> point;       // index into the input points, per linked corner
    std::vector<cv::Point2f> pos_px;  // their positions [px]
    size_t rejected = 0;              // input points left out

    int32_t find(cv::Point2i uv) const;  // index into uv/point/pos_px, or -1
};

// Links the points into the largest consistent grid. Errors: no fabric (too few corners linked).
Result<Lattice> build_lattice(const std::vector<LatticePoint>& points, const LatticeParams& params);

}  // namespace skincap::core
