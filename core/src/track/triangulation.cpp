// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/triangulation.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>

namespace skincap::core {

NormalizedView normalized_view(const StereoCalibration& calib, int view) {
    const cv::Matx33d R = calib.rotation(view);
    const cv::Vec3d t = calib.translation_mm(view);
    NormalizedView v;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c)
            v.P(r, c) = R(r, c);
        v.P(r, 3) = t[r];
    }
    return v;
}

namespace {

// The eigenvector of the smallest eigenvalue of the symmetric positive semi-definite A^T A, i.e.
// A's right singular vector of its smallest singular value (the DLT solution). Inverse iteration on
// an LDLT factorisation: with one eigenvalue near zero and the others far above it (two or more
// rays that pin a point down), two steps reach double precision, at a fifth of the cost of a full
// 4x4 eigen decomposition. Where the pivots do not show one clear null direction, the full
// decomposition decides (and rejects rays that leave two).
bool smallest_eigenvector(const Eigen::Matrix4d& M, Eigen::Vector4d& out) {
    const double tr = M.trace();
    if (!(tr > 0))
        return false;
    Eigen::LDLT<Eigen::Matrix4d> ldlt(M + Eigen::Matrix4d::Identity() * (1e-13 * tr));
    if (ldlt.info() == Eigen::Success) {
        Eigen::Vector4d d = ldlt.vectorD().cwiseAbs();
        std::sort(d.data(), d.data() + 4);
        // One tiny pivot (the null direction), the next well clear of it.
        if (d[1] > 1e-9 * tr && d[0] < 1e-3 * d[1]) {
            Eigen::Vector4d x(0, 0, 1, 1);
            for (int it = 0; it < 3; ++it) {
                x = ldlt.solve(x);
                const double nx = x.norm();
                if (!(nx > 0) || !std::isfinite(nx))
                    break;
                x /= nx;
            }
            if (x.allFinite()) {
                out = x;
                return true;
            }
        }
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(M);
    if (es.info() != Eigen::Success)
        return false;
    // Rays that do not pin a point down (one camera twice, parallel rays) leave a second null
    // direction: the two smallest eigenvalues are then both ~0.
    const Eigen::Vector4d ev = es.eigenvalues();  // ascending
    if (ev[1] <= 1e-14 * ev[3])
        return false;
    out = es.eigenvectors().col(0);
    return true;
}

}  // namespace

bool triangulate_dlt(const NormalizedView* views, const cv::Point2d* x, size_t n,
                     cv::Point3d& out) {
    if (n < 2)
        return false;
    // Each view gives two rows of A X = 0: x*P3 - P1 and y*P3 - P2. The solution is A's right
    // singular vector of the smallest singular value, i.e. the eigenvector of the smallest
    // eigenvalue of the 4x4 matrix A^T A, which costs the same for any N.
    Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
    for (size_t i = 0; i < n; ++i) {
        const cv::Matx34d& P = views[i].P;
        for (int k = 0; k < 2; ++k) {
            const double coord = k == 0 ? x[i].x : x[i].y;
            Eigen::Vector4d row;
            // Translation in metres keeps A^T A well conditioned (X ~ 1 instead of ~1000).
            for (int c = 0; c < 4; ++c) {
                const double scale = c == 3 ? 1e-3 : 1.0;
                row[c] = scale * (coord * P(2, c) - P(k, c));
            }
            AtA.noalias() += row * row.transpose();
        }
    }
    Eigen::Vector4d X;
    if (!smallest_eigenvector(AtA, X))
        return false;
    const double w = X[3] * 1e-3;  // back to millimetres
    out = cv::Point3d(X[0] / w, X[1] / w, X[2] / w);
    // In front of every camera (cheirality).
    for (size_t i = 0; i < n; ++i) {
        const cv::Matx34d& P = views[i].P;
        const double z = P(2, 0) * out.x + P(2, 1) * out.y + P(2, 2) * out.z + P(2, 3);
        if (z <= 0)
            return false;
    }
    return true;
}

void normalize_points(const StereoCalibration& calib, int view, std::vector<cv::Point2d>& pts) {
    if (pts.empty())
        return;
    const cv::Mat K(calib.intrinsics(view));
    std::vector<cv::Point2d> out;
    cv::undistortPoints(pts, out, K, calib.distortion(view));
    pts.swap(out);
}

}  // namespace skincap::core
