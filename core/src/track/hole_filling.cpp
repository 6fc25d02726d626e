// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/hole_filling.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Geometry>

namespace skincap::core {
namespace {

Eigen::Vector3d vec(const cv::Point3f& p) {
    return {double(p.x), double(p.y), double(p.z)};
}
cv::Point3f point(const Eigen::Vector3d& v) {
    return {float(v.x()), float(v.y()), float(v.z())};
}

// Over-relaxation factor of si's Gauss-Seidel sweeps: converges for any 0 < w < 2 (the energy is
// a convex quadratic in the hole's positions); 1.5 needs a fraction of plain Gauss-Seidel's sweeps.
constexpr double kSor = 1.5;
// A grid-edge frame needs its two tangents this far from parallel (sine of their angle).
constexpr double kMinSine = 0.2;
// tti: a local rotation larger than this between two frames is not skin turning (at 60 Hz that
// is 1200 deg/s) but a frame built from a bad position; such a source turns nothing.
constexpr double kMaxTurnRad = 20.0 * 3.14159265358979323846 / 180.0;

// An orthonormal frame from a vertex's u and v tangents, symmetric in u and v (the bisectors of
// the two directions, so a shear between the steps turns neither tangent preferentially).
bool edge_frame(const Eigen::Vector3d& tu, const Eigen::Vector3d& tv, Eigen::Matrix3d& f) {
    const double lu = tu.norm(), lv = tv.norm();
    if (lu < 1e-9 || lv < 1e-9)
        return false;
    const Eigen::Vector3d eu = tu / lu, ev = tv / lv;
    if (eu.cross(ev).norm() < kMinSine)
        return false;
    const Eigen::Vector3d a = (eu + ev).normalized(), b = (eu - ev).normalized();
    const Eigen::Vector3d e1 = (a + b).normalized(), e2 = (a - b).normalized();
    f.col(0) = e1;
    f.col(1) = e2;
    f.col(2) = e1.cross(e2);
    return true;
}

}  // namespace

const char* fill_method_name(FillMethod m) {
    switch (m) {
        case FillMethod::si:
            return "si";
        case FillMethod::atd:
            return "atd";
        case FillMethod::tti:
            return "tti";
    }
    return "?";
}

Result<FillMethod> fill_method_from_name(std::string_view name) {
    for (FillMethod m : {FillMethod::si, FillMethod::atd, FillMethod::tti}) {
        if (name == fill_method_name(m))
            return m;
    }
    return make_error(Errc::invalid_argument,
                      "fill method '" + std::string(name) + "' unknown (si, atd, tti)");
}

Result<size_t> HoleFiller::fill(const MeshTopology& topo, FillMethod method,
                                const std::vector<cv::Point3f>& prev_mm,
                                const std::vector<uint8_t>& prev_known,
                                std::vector<cv::Point3f>& cur_mm,
                                const std::vector<uint8_t>& cur_known,
                                std::vector<uint8_t>& filled) {
    const size_t n = topo.vertex_count();
    auto size_error = [n](const char* what, size_t got) {
        return make_error(Errc::invalid_argument, std::string("fill_holes: ") + what + " has " +
                                                      std::to_string(got) + " entries, topology " +
                                                      std::to_string(n) + " vertices");
    };
    if (topo.neighbours.size() != n)
        return size_error("topology.neighbours", topo.neighbours.size());
    if (prev_mm.size() != n)
        return size_error("prev_mm", prev_mm.size());
    if (prev_known.size() != n)
        return size_error("prev_known", prev_known.size());
    if (cur_mm.size() != n)
        return size_error("cur_mm", cur_mm.size());
    if (cur_known.size() != n)
        return size_error("cur_known", cur_known.size());
    for (size_t i = 0; i < n; ++i) {
        for (int32_t j : topo.neighbours[i]) {
            if (j < -1 || j >= int32_t(n))
                return make_error(Errc::invalid_argument,
                                  "fill_holes: vertex " + std::to_string(i) + " has neighbour " +
                                      std::to_string(j) + " outside the topology");
        }
    }
    if (int(method) < 0 || int(method) >= kFillMethodCount)
        return make_error(Errc::invalid_argument, "fill_holes: unknown method");

    // resize/assign keep their capacity: no allocation once the vertex count has been seen.
    filled.assign(n, 0);
    ring_.assign(n, -1);
    avail_.assign(n, 0);
    order_.clear();
    ring_start_.clear();

    // Rings: ring 1 = hidden vertices next to a known one, ring k+1 = hidden vertices next to
    // ring k (breadth first). Hidden vertices never reached have no known vertex in their hole.
    ring_start_.push_back(0);
    for (size_t i = 0; i < n; ++i) {
        if (cur_known[i]) {
            ring_[i] = 0;
            avail_[i] = 1;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        if (cur_known[i])
            continue;
        for (int32_t j : topo.neighbours[i]) {
            if (j >= 0 && cur_known[size_t(j)]) {
                ring_[i] = 1;
                order_.push_back(int32_t(i));
                break;
            }
        }
    }
    for (int k = 1; ring_start_.back() < order_.size(); ++k) {
        const size_t begin = ring_start_.back(), end = order_.size();
        ring_start_.push_back(end);
        for (size_t q = begin; q < end; ++q) {
            for (int32_t j : topo.neighbours[size_t(order_[q])]) {
                if (j >= 0 && ring_[size_t(j)] < 0) {
                    ring_[size_t(j)] = k + 1;
                    order_.push_back(j);
                }
            }
        }
    }
    // ring_start_ ends with order_.size(): rings r = 0.. are order_[ring_start_[r], [r + 1]).

    auto usable = [&](int32_t j) {  // a source for atd / tti: known or filled at t, and at t-1
        return j >= 0 && avail_[size_t(j)] && prev_known[size_t(j)];
    };
    auto mean_of_available = [&](size_t i, Eigen::Vector3d& out) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        int m = 0;
        for (int32_t j : topo.neighbours[i]) {
            if (j >= 0 && avail_[size_t(j)]) {
                sum += vec(cur_mm[size_t(j)]);
                ++m;
            }
        }
        out = sum / double(m);  // m >= 1: every ring vertex has a source in the rings before
    };

    // si's first estimate: each grid line from the hole's edge continued by one step (the mean
    // of 2 X(j) - X(jj) over the lines j, jj that reach the vertex), else the neighbours' mean.
    auto extrapolate = [&](size_t i, Eigen::Vector3d& out) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        int m = 0;
        for (size_t k = 0; k < 4; ++k) {
            const int32_t j = topo.neighbours[i][k];
            if (j < 0 || !avail_[size_t(j)])
                continue;
            const int32_t jj = topo.neighbours[size_t(j)][k];
            if (jj < 0 || !avail_[size_t(jj)])
                continue;
            sum += 2.0 * vec(cur_mm[size_t(j)]) - vec(cur_mm[size_t(jj)]);
            ++m;
        }
        if (m > 0)
            out = sum / double(m);
        return m > 0;
    };

    if (method == FillMethod::tti) {
        rot_state_.assign(n, 0);
        rot_.resize(n);
    }
    // tti: vertex j's local rotation t-1 -> t from its grid-edge frames. Each tangent uses the
    // same neighbours at both steps (central difference where both exist, else one-sided), and
    // only measured ones (known value 1 at both steps): a frame built from fills or one-view
    // estimates turns the hole by their errors, which grow ring after ring (on the occlusion
    // scenario, state-2 RMSE 2.3 mm with them, 0.3 mm without). A filled vertex carries the
    // rotation it was filled with instead (set below), so deep rings turn as the hole's edge does.
    auto measured = [&](int32_t j) {
        return j >= 0 && cur_known[size_t(j)] == 1 && prev_known[size_t(j)] == 1;
    };
    // A source's offset at t-1 longer than twice the mean measured edge is not one square of
    // fabric: the hidden vertex's t-1 position and the source's are of different times (a vertex
    // long hidden behind a sleeve next to one that just joined across its seam). Carried over, it
    // throws the fill across the arm; such sources are left out.
    double edge_sum_mm = 0;
    size_t edge_count = 0;
    for (size_t i = 0; i < n; ++i) {
        if (!measured(int32_t(i)))
            continue;
        for (size_t k = 0; k < 2; ++k) {
            const int32_t j = topo.neighbours[i][k];
            if (measured(j)) {
                edge_sum_mm += (vec(prev_mm[i]) - vec(prev_mm[size_t(j)])).norm();
                ++edge_count;
            }
        }
    }
    const double max_offset_mm = edge_count > 0 ? 2.0 * edge_sum_mm / double(edge_count)
                                                : std::numeric_limits<double>::infinity();
    auto rotation = [&](int32_t jj) -> const Eigen::Matrix3d* {
        const size_t j = size_t(jj);
        if (rot_state_[j] == 0) {
            rot_state_[j] = 2;
            Eigen::Vector3d t[2][2];  // [axis u, v][step t-1, t]
            bool ok = true;
            for (int axis = 0; axis < 2 && ok; ++axis) {
                const int32_t a = topo.neighbours[j][size_t(axis)];      // +u or +v
                const int32_t b = topo.neighbours[j][size_t(axis + 2)];  // -u or -v
                const bool ua = measured(a), ub = measured(b);
                const int32_t hi = ua ? a : jj, lo = ub ? b : jj;
                ok = ua || ub;
                if (ok) {
                    t[axis][0] = vec(prev_mm[size_t(hi)]) - vec(prev_mm[size_t(lo)]);
                    t[axis][1] = vec(cur_mm[size_t(hi)]) - vec(cur_mm[size_t(lo)]);
                }
            }
            Eigen::Matrix3d f0, f1;
            if (ok && edge_frame(t[0][0], t[1][0], f0) && edge_frame(t[0][1], t[1][1], f1)) {
                rot_[j] = f1 * f0.transpose();
                if (Eigen::AngleAxisd(rot_[j]).angle() <= kMaxTurnRad)
                    rot_state_[j] = 1;
            }
        }
        return rot_state_[j] == 1 ? &rot_[j] : nullptr;
    };

    for (size_t r = 0; r + 1 < ring_start_.size(); ++r) {
        const size_t begin = ring_start_[r], end = ring_start_[r + 1];
        for (size_t q = begin; q < end; ++q) {
            const size_t i = size_t(order_[q]);
            Eigen::Vector3d x;
            bool done = false, stale = false;
            if (method != FillMethod::si && prev_known[i]) {
                const Eigen::Vector3d xi0 = vec(prev_mm[i]);
                // tti: the rotation applied is the mean of the sources' rotations (quaternions
                // on one hemisphere, summed and normalised): still exact for a rigid motion, and
                // about half the noise of each source turning its own offset.
                Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
                if (method == FillMethod::tti) {
                    Eigen::Vector4d qsum = Eigen::Vector4d::Zero();
                    for (int32_t j : topo.neighbours[i]) {
                        const Eigen::Matrix3d* r = usable(j) ? rotation(j) : nullptr;
                        if (!r)
                            continue;
                        Eigen::Vector4d q = Eigen::Quaterniond(*r).coeffs();
                        if (q.dot(qsum) < 0)
                            q = -q;
                        qsum += q;
                    }
                    // No valid frame around (a thin strip): atd's unturned offsets.
                    if (qsum.norm() > 1e-9) {
                        rot = Eigen::Quaterniond(qsum.normalized()).toRotationMatrix();
                        rot_[i] = rot;
                        rot_state_[i] = 1;
                    }
                }
                Eigen::Vector3d sum = Eigen::Vector3d::Zero();
                int m = 0;
                for (int32_t j : topo.neighbours[i]) {
                    if (!usable(j))
                        continue;
                    const Eigen::Vector3d offset = xi0 - vec(prev_mm[size_t(j)]);
                    if (offset.norm() > max_offset_mm) {
                        stale = true;
                        continue;
                    }
                    // atd: xi0 + (xj1 - xj0) = xj1 + (xi0 - xj0), the offset carried unturned.
                    sum += vec(cur_mm[size_t(j)]) + rot * offset;
                    ++m;
                }
                if (m > 0) {
                    x = sum / double(m);
                    done = true;
                }
            }
            if (!done && (method == FillMethod::si || stale))
                done = extrapolate(i, x);
            if (!done)
                mean_of_available(i, x);
            cur_mm[i] = point(x);
            filled[i] = 1;
        }
        // The ring becomes a source only once it is complete: the result does not depend on the
        // order of the vertices within a ring.
        for (size_t q = begin; q < end; ++q)
            avail_[size_t(order_[q])] = 1;
    }

    if (method == FillMethod::si) {
        // Relaxation over the hole, the known vertices fixed: Gauss-Seidel (over-relaxed) descent
        // of the bending energy along the grid lines, the sum of squared second differences
        // X(a) - 2 X(b) + X(c) over every three consecutive vertices of a u or v line. Unlike a
        // membrane (each vertex at its neighbours' mean), it is exact on a plane also where the
        // hole reaches the lattice's border, and it continues the surface's curvature from the
        // hole's edge instead of cutting the chord (the arm is a cylinder of a few squares'
        // radius).
        for (int sweep = 0; sweep < si_max_sweeps; ++sweep) {
            double moved2 = 0;
            for (int32_t ii : order_) {
                const size_t i = size_t(ii);
                const Eigen::Vector3d x = vec(cur_mm[i]);
                Eigen::Vector3d grad = Eigen::Vector3d::Zero();  // sum of c * residual
                double c2 = 0;                                   // sum of c^2
                for (size_t axis = 0; axis < 2; ++axis) {
                    const int32_t plus = topo.neighbours[i][axis];
                    const int32_t minus = topo.neighbours[i][axis + 2];
                    const bool hp = plus >= 0 && avail_[size_t(plus)];
                    const bool hm = minus >= 0 && avail_[size_t(minus)];
                    if (hp && hm) {  // i in the middle: c = -2
                        grad += -2.0 *
                                (vec(cur_mm[size_t(minus)]) - 2.0 * x + vec(cur_mm[size_t(plus)]));
                        c2 += 4;
                    }
                    if (hp) {  // i at the start of (i, plus, plus2): c = 1
                        const int32_t p2 = topo.neighbours[size_t(plus)][axis];
                        if (p2 >= 0 && avail_[size_t(p2)]) {
                            grad += x - 2.0 * vec(cur_mm[size_t(plus)]) + vec(cur_mm[size_t(p2)]);
                            c2 += 1;
                        }
                    }
                    if (hm) {
                        const int32_t m2 = topo.neighbours[size_t(minus)][axis + 2];
                        if (m2 >= 0 && avail_[size_t(m2)]) {
                            grad += x - 2.0 * vec(cur_mm[size_t(minus)]) + vec(cur_mm[size_t(m2)]);
                            c2 += 1;
                        }
                    }
                }
                if (c2 == 0)
                    continue;  // on no grid line of three: keeps its first estimate
                const Eigen::Vector3d step = -kSor * grad / c2;
                cur_mm[i] = point(x + step);
                moved2 = std::max(moved2, step.squaredNorm());
            }
            if (moved2 <= si_tolerance_mm * si_tolerance_mm)
                break;
        }
    }
    return order_.size();
}

Result<size_t> fill_holes(const MeshTopology& topo, FillMethod method,
                          const std::vector<cv::Point3f>& prev_mm,
                          const std::vector<uint8_t>& prev_known, std::vector<cv::Point3f>& cur_mm,
                          const std::vector<uint8_t>& cur_known, std::vector<uint8_t>& filled) {
    HoleFiller filler;
    return filler.fill(topo, method, prev_mm, prev_known, cur_mm, cur_known, filled);
}

}  // namespace skincap::core
