// SPDX-License-Identifier: Apache-2.0
// One-view occluded points by triangle pose estimation (paper section 6.3). A corner that fails the
// validity criterion but is still seen in one view lies on that view's ray Q(lambda) = C + lambda
// d. Its depth lambda (jointly with the other one-view corners it shares edges with) minimises
//   f(lambda) = sum over edges (|Q_a(lambda_a) - Q_b(lambda_b)| - d_ab)^2,
// d_ab the edge's length in the previous frame (the fabric barely stretches between two frames);
// an edge to a triangulated corner uses that corner's fixed position. Started from the last known
// depths, which picks the right one of the two depths a sphere cuts a ray at.
//
// Method: full Newton with the exact Hessian, as the paper says. The residuals are not small where
// the fabric stretched between the frames, so the Hessian's second-order term matters there, and
// Gauss-Newton (which drops it) converges only linearly; with the exact Hessian a step costs the
// same (one n x n Cholesky, n <= ~30) and converges quadratically. Safeguards so that it never
// diverges: where the Hessian is not positive definite (the start sits between the two roots, the
// fabric shortened), it is shifted by a multiple of the identity past its smallest eigenvalue
// (Levenberg-Marquardt style damping); each depth's step is capped at max_step_mm; the step is cut
// back so that no depth loses more than half of itself (depths stay positive: in front of the
// camera); and a backtracking (Armijo) line search makes every accepted step lower f. On a point
// of zero gradient that is not a minimum, it leaves along the eigenvector of negative curvature.
//
// Limit: where an edge is nearly square to the ray (the part of the surface that faces the camera)
// its length barely depends on the depth, so a length error dL moves the depth by
// dL / cos(edge, ray), up to sqrt(2 L dL); where all of a corner's edges are square to its ray the
// minimum is singular and Newton converges linearly (by 2/3 a step) instead of quadratically.
// Beyond the paper, OneViewBend terms keep each grid line's second difference near its last
// value; they are linear in the depths and fix exactly that free direction (test_one_view: 5 %
// stretch with image noise, mean error 1.37 -> 0.54 mm at the tracker's weight 0.3). The tracker
// adds them by default.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

// A view's ray in the left-camera frame: origin the view's centre [mm], dir a unit vector towards
// the scene. Q(lambda) = origin + lambda dir, lambda the distance from the centre [mm].
struct ViewRay {
    cv::Point3d origin_mm;
    cv::Vec3d dir;
};

// The ray of a pixel [px, distorted] of view 0 (left) or 1 (right). Errors: bad view, non-finite
// pixel.
Result<ViewRay> ray_of(const StereoCalibration& calib, int view, cv::Point2f px);
// The same for many pixels of one view (one undistortion call).
Result<std::vector<ViewRay>> rays_of(const StereoCalibration& calib, int view,
                                     const std::vector<cv::Point2f>& px);

// lambda of the point of the ray closest to point_mm (the depth a previous frame's position gives).
double depth_along(const ViewRay& ray, const cv::Point3d& point_mm);

struct OneViewUnknown {
    ViewRay ray;     // dir need not be unit; lambda is then in units of |dir| (ray_of's are unit)
    double lambda0;  // start: the last known depth, > 0
};

struct OneViewEdge {
    int a = 0;             // index into unknowns
    int b = 0;             // index into unknowns, or into fixed_mm when b_fixed
    bool b_fixed = false;  // b is a triangulated (fixed) corner
    double length_mm = 0;  // the edge's length in the previous frame, > 0
};

// Each unknown needs at least two edges (the paper's triangle: a corner of the grid always has two
// neighbours or more). One edge leaves the depth undetermined (a sphere cuts a ray twice, or a
// single point of two unknowns slides): solve_one_view() rejects it, naming the unknown; the caller
// leaves such a corner to hole filling (section 6.4) and solves the rest. Beyond the paper, one
// edge is enough where a bend of positive weight joins the unknown to two fixed corners (the end
// of a grid line that goes on through valid corners): that bend's residual alone fixes the depth.
// Bending (not in the paper): three consecutive corners a, b, c of a grid line keep their second
// difference X_a - 2 X_b + X_c near its value of the previous frame (the fabric's curvature
// changes little in a frame). Where the surface faces the camera, the edge lengths leave a depth
// free to first order (see Limit above); this residual is linear in the depths and pins them, and
// it costs weight^2 |X_a - 2 X_b + X_c - target|^2. Each end refers to an unknown or, with
// fixed[k], to fixed_mm.
struct OneViewBend {
    int idx[3] = {0, 0, 0};  // a, b (the middle), c
    bool fixed[3] = {false, false, false};
    cv::Vec3d target_mm;  // X_a - 2 X_b + X_c in the previous frame [mm]
    double weight = 1.0;  // relative to an edge's residual (both in mm); the tracker uses 0.3
};

struct OneViewProblem {
    std::vector<OneViewUnknown> unknowns;
    std::vector<cv::Point3d> fixed_mm;  // triangulated corners, left-camera frame [mm]
    std::vector<OneViewEdge> edges;     // each pair once
    std::vector<OneViewBend> bends;     // optional; each needs at least one unknown
};

struct OneViewParams {
    int max_iterations = 20;
    double tolerance_mm = 1e-4;  // converged when no depth moves more than this in a step [mm]
    double max_step_mm = 20.0;   // per depth and step [mm]: about a square, more than a frame moves
};

struct OneViewSolution {
    std::vector<double> lambda;          // one per unknown
    std::vector<cv::Point3d> points_mm;  // Q(lambda), left-camera frame [mm]
    int iterations = 0;  // Newton steps computed, the last one the step below tolerance_mm
    // The last step was below tolerance_mm at a point whose Hessian is positive definite (an
    // isolated minimum). false: ran out of iterations, or stopped on a flat or saddle point; the
    // depths are then the best found (lowest f), but the caller should not trust them.
    bool converged = false;
    double rms_residual_mm = 0;  // sqrt(f / edges) at the solution [mm]
    double max_residual_mm = 0;  // largest | |Q_a - Q_b| - d_ab | [mm] (edges only)
};

// Errors (invalid_argument, naming the unknown, edge or fixed point): non-finite or zero ray,
// lambda0 <= 0 or non-finite, an index out of range, an edge from an unknown to itself, a length
// <= 0 or non-finite, an unknown with fewer than two edges (one, unless a bend pins it, above). No
// unknowns: an empty solution.
Result<OneViewSolution> solve_one_view(const OneViewProblem& problem,
                                       const OneViewParams& params = {});

}  // namespace skincap::core
