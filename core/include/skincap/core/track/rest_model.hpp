// SPDX-License-Identifier: Apache-2.0
// The rest model (paper sections 5.1, 5.2, 6.1): frame 0's lattice registered between the two
// views, triangulated, with the fabric's edge statistics. Every later frame is tracked against it
// (its file, so that a restarted appliance resumes without a new rest pose:
// io/rest_model_file.hpp).
#pragma once

#include <array>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"
#include "skincap/core/track/lattice.hpp"
#include "skincap/core/track/xcorner.hpp"

namespace skincap::core {

struct RestModel {
    std::shared_ptr<const MeshTopology> topology;     // (u,v) = the left view's lattice coordinates
    std::vector<cv::Point3f> rest_pos_mm;             // per vertex, left-camera frame [mm]
    std::array<std::vector<cv::Point2f>, 2> rest_px;  // per view, per vertex [px]
    std::array<std::vector<int8_t>, 2> polarity;      // per view, per vertex (+1/-1, 0 unknown)
    double square_mm = 0;                             // the fabric's nominal square (fabric.yml)
    double mu_mm = 0;     // paper 6.1: mean over points of their mean neighbour distance
    double sigma_mm = 0;  // and its standard deviation
    // How the right view's lattice maps onto the model's: uv_right = rot^k(uv) + offset.
    int right_rotation = 0;
    cv::Point2i right_offset{0, 0};
};

struct RestParams {
    LatticeParams lattice;
    double max_epipolar_px = 1.5;   // a stereo match lies this close to its epipolar line [px]
    double edge_tolerance = 0.35;   // triangulated edges within this fraction of square_mm fit
    double min_fit_fraction = 0.6;  // of the matched corners, for a registration to count
    double ambiguity_ratio = 0.8;   // runner-up score over best above this: ambiguous
};

struct RestDiagnostics {
    size_t corners[2] = {0, 0};  // detected per view
    size_t lattice[2] = {0, 0};  // linked into each view's lattice
    size_t candidates = 0;       // registrations scored
    double best_score = 0, runner_up_score = 0;
    double median_epipolar_px = 0;
};

// Builds the rest model from each view's detected corners (positions and polarity). Errors say why:
// no fabric seen, too few corners, stereo registration ambiguous.
Result<RestModel> build_rest_model(const std::array<std::vector<LatticePoint>, 2>& corners,
                                   const StereoCalibration& calib, double square_mm,
                                   const RestParams& params, RestDiagnostics* diag = nullptr);

// The same from the rest pose's two images: X-corners detected in each view, then as above.
Result<RestModel> rest_model_from_images(const cv::Mat& left, const cv::Mat& right,
                                         const StereoCalibration& calib, double square_mm,
                                         const XCornerParams& xcorner, const RestParams& params,
                                         RestDiagnostics* diag = nullptr);

// A sleeve whose grid closes on itself (fabric.yml around_squares > 0): sets the rest topology's
// period on the grid axis that goes around, so that the lattice, growing as the arm turns, meets
// the corners it started from across the seam instead of adding them again. The axis is the one
// along which the rest pose's grid lines turn (by about 2 pi / around_squares a square; the lines
// along the sleeve hardly turn). around_squares 0 leaves the model open. Errors
// (invalid_argument): a period below 3; no grid line of three corners to tell the axes apart;
// neither axis turning clearly more than the other; a rest lattice wider around than the period;
// a period far (below 0.6 or above 1.6 times) from 2 pi over the lines' mean turn a square. A
// period off by a square or two is not caught: the lattice would then merge different corners at
// the seam.
Status close_around(RestModel& model, int around_squares);

// Paper 6.1: D_i = mean distance of point i to its present neighbours; mu = mean D_i,
// sigma = standard deviation of D_i, over points with at least one neighbour where valid[i].
void edge_statistics(const MeshTopology& topo, const std::vector<cv::Point3f>& pos_mm,
                     const std::vector<uint8_t>& valid, double& mu_mm, double& sigma_mm);

}  // namespace skincap::core
