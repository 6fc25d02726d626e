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
//
// First without pivoting, by hand: for rays that meet (directions at infinity, the leading 3x3
// block, well determined) the one small pivot is the last, and Eigen's pivoted 4x4 LDLT costs four
// times as much (0.29 against 0.07 us a point here: 9 % of a frame's tracking for 930 corners).
// Anything else goes to the pivoted path below.
bool smallest_eigenvector_unpivoted(const Eigen::Matrix4d& M, double tr, Eigen::Vector4d& out) {
    double L[4][4] = {}, d[4], inv_d[4];
    const double reg = 1e-13 * tr;
#pragma GCC unroll 4
    for (int j = 0; j < 4; ++j) {
        double dj = M(j, j) + reg;
#pragma GCC unroll 4
        for (int k = 0; k < j; ++k)
            dj -= L[j][k] * L[j][k] * d[k];
        d[j] = dj;
        if (j < 3 && !(dj > 1e-9 * tr))
            return false;  // not the leading block of meeting rays
        inv_d[j] = 1.0 / dj;
#pragma GCC unroll 4
        for (int i = j + 1; i < 4; ++i) {
            double s = M(i, j);
#pragma GCC unroll 4
            for (int k = 0; k < j; ++k)
                s -= L[i][k] * L[j][k] * d[k];
            L[i][j] = s * inv_d[j];
        }
    }
    if (!(std::fabs(d[3]) < 1e-3 * std::min({d[0], d[1], d[2]})) || d[3] == 0)
        return false;
    // The start: M's null vector if d[3] were 0 (L^-T e4); inverse iteration refines it.
    double x[4] = {0, 0, 0, 1};
    for (int it = 0; it < 3; ++it) {
        if (it > 0) {
#pragma GCC unroll 4
            for (int i = 1; i < 4; ++i)  // L y = x
#pragma GCC unroll 4
                for (int k = 0; k < i; ++k)
                    x[i] -= L[i][k] * x[k];
#pragma GCC unroll 4
            for (int i = 0; i < 4; ++i)
                x[i] *= inv_d[i];
        }
#pragma GCC unroll 4
        for (int i = 2; i >= 0; --i)  // L^T z = y
#pragma GCC unroll 4
            for (int k = i + 1; k < 4; ++k)
                x[i] -= L[k][i] * x[k];
        const double nx = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]);
        if (!(nx > 0) || !std::isfinite(nx))
            return false;
        const double inv = 1.0 / nx;
        for (double& c : x)
            c *= inv;
    }
    out = Eigen::Vector4d(x[0], x[1], x[2], x[3]);
    return true;
}

bool smallest_eigenvector(const Eigen::Matrix4d& M, Eigen::Vector4d& out) {
    const double tr = M.trace();
    if (!(tr > 0))
        return false;
    if (smallest_eigenvector_unpivoted(M, tr, out))
        return true;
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
    // Accumulated in the lower triangle by hand (Eigen's 4x4 outer products cost more than the
    // solve).
    double m[4][4] = {};
    for (size_t i = 0; i < n; ++i) {
        const cv::Matx34d& P = views[i].P;
        for (int k = 0; k < 2; ++k) {
            const double coord = k == 0 ? x[i].x : x[i].y;
            double row[4];
            // Translation in metres keeps A^T A well conditioned (X ~ 1 instead of ~1000).
#pragma GCC unroll 4
            for (int c = 0; c < 4; ++c) {
                const double scale = c == 3 ? 1e-3 : 1.0;
                row[c] = scale * (coord * P(2, c) - P(k, c));
            }
#pragma GCC unroll 4
            for (int r = 0; r < 4; ++r)
#pragma GCC unroll 4
                for (int c = 0; c <= r; ++c)
                    m[r][c] += row[r] * row[c];
        }
    }
    Eigen::Matrix4d AtA;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c <= r; ++c)
            AtA(r, c) = AtA(c, r) = m[r][c];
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
