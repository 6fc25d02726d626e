// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/one_view.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "skincap/core/track/triangulation.hpp"

namespace skincap::core {

namespace {

bool finite3(const cv::Point3d& p) {
    return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
}
bool finite3(const cv::Vec3d& v) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}
Eigen::Vector3d eig(const cv::Point3d& p) {
    return {p.x, p.y, p.z};
}
Eigen::Vector3d eig(const cv::Vec3d& v) {
    return {v[0], v[1], v[2]};
}

Error bad(std::string what) {
    return make_error(Errc::invalid_argument, "solve_one_view: " + std::move(what));
}

// The problem in unit directions: depth m_i = lambda_i |dir_i| is then a distance [mm], so that
// tolerances, step caps and the Hessian's scale are the same for every unknown.
struct Work {
    int n = 0;
    std::vector<Eigen::Vector3d> origin, dir, fixed;
    const std::vector<OneViewEdge>* edges = nullptr;
    const std::vector<OneViewBend>* bends = nullptr;

    Eigen::Vector3d point(const Eigen::VectorXd& m, int i) const {
        return origin[i] + m[i] * dir[i];
    }
    Eigen::Vector3d other(const Eigen::VectorXd& m, const OneViewEdge& e) const {
        return e.b_fixed ? fixed[e.b] : point(m, e.b);
    }

    // F = 1/2 sum r^2 (the paper's f halved, so that g and H carry no factor 2).
    double cost(const Eigen::VectorXd& m) const {
        double F = 0;
        for (const OneViewEdge& e : *edges) {
            const double r = (point(m, e.a) - other(m, e)).norm() - e.length_mm;
            F += r * r;
        }
        for (const OneViewBend& b : *bends)
            F += b.weight * b.weight * bend_residual(m, b).squaredNorm();
        return 0.5 * F;
    }

    Eigen::Vector3d end(const Eigen::VectorXd& m, const OneViewBend& b, int k) const {
        return b.fixed[k] ? fixed[b.idx[k]] : point(m, b.idx[k]);
    }
    Eigen::Vector3d bend_residual(const Eigen::VectorXd& m, const OneViewBend& b) const {
        return end(m, b, 0) - 2.0 * end(m, b, 1) + end(m, b, 2) -
               Eigen::Vector3d(b.target_mm[0], b.target_mm[1], b.target_mm[2]);
    }

    // Gradient and exact Hessian of F. Per edge, with D = Q_a - Q_b, len = |D|, u = D / len,
    // r = len - d_ab, j_a = u.d_a, j_b = -u.d_b:
    //   g += r j,   H += j j^T + r d2len,
    //   d2len/dm_a2 = (1 - j_a^2) / len,  d2len/dm_b2 = (1 - j_b^2) / len,
    //   d2len/dm_a dm_b = -(d_a.d_b + j_a j_b) / len.
    void derivatives(const Eigen::VectorXd& m, Eigen::VectorXd& g, Eigen::MatrixXd& H) const {
        g.setZero();
        H.setZero();
        for (const OneViewEdge& e : *edges) {
            const Eigen::Vector3d D = point(m, e.a) - other(m, e);
            // Two coincident points have no direction; a floor keeps the terms finite (the edge's
            // residual then pushes them apart through the other edges' steps).
            const double len = std::max(D.norm(), 1e-9);
            const Eigen::Vector3d u = D / len;
            const double r = len - e.length_mm;
            const double ja = u.dot(dir[e.a]);
            g[e.a] += r * ja;
            H(e.a, e.a) += ja * ja + r * (1 - ja * ja) / len;
            if (!e.b_fixed) {
                const double jb = -u.dot(dir[e.b]);
                g[e.b] += r * jb;
                H(e.b, e.b) += jb * jb + r * (1 - jb * jb) / len;
                const double ab = ja * jb - r * (dir[e.a].dot(dir[e.b]) + ja * jb) / len;
                H(e.a, e.b) += ab;
                H(e.b, e.a) += ab;
            }
        }
        // Bends are linear in the depths: residual r, dr/dm_k = c_k d_k (c = 1, -2, 1), so
        // g += w^2 J^T r and H += w^2 J^T J exactly.
        constexpr double coef[3] = {1.0, -2.0, 1.0};
        for (const OneViewBend& b : *bends) {
            const Eigen::Vector3d r = bend_residual(m, b);
            const double w2 = b.weight * b.weight;
            for (int k = 0; k < 3; ++k) {
                if (b.fixed[k])
                    continue;
                const Eigen::Vector3d jk = coef[k] * dir[b.idx[k]];
                g[b.idx[k]] += w2 * jk.dot(r);
                for (int l = 0; l < 3; ++l) {
                    if (!b.fixed[l])
                        H(b.idx[k], b.idx[l]) += w2 * jk.dot(coef[l] * dir[b.idx[l]]);
                }
            }
        }
    }
};

Status validate(const OneViewProblem& p) {
    const int n = static_cast<int>(p.unknowns.size());
    for (int i = 0; i < n; ++i) {
        const OneViewUnknown& u = p.unknowns[i];
        const std::string name = "unknown " + std::to_string(i);
        if (!finite3(u.ray.origin_mm) || !finite3(u.ray.dir))
            return bad(name + ": ray not finite");
        if (!(cv::norm(u.ray.dir) > 0))
            return bad(name + ": ray direction is zero");
        if (!std::isfinite(u.lambda0) || !(u.lambda0 > 0))
            return bad(name + ": lambda0 must be finite and > 0 (in front of the camera)");
    }
    for (size_t k = 0; k < p.fixed_mm.size(); ++k)
        if (!finite3(p.fixed_mm[k]))
            return bad("fixed point " + std::to_string(k) + " not finite");
    std::vector<int> degree(n, 0);
    const int nf = static_cast<int>(p.fixed_mm.size());
    for (size_t k = 0; k < p.edges.size(); ++k) {
        const OneViewEdge& e = p.edges[k];
        const std::string name = "edge " + std::to_string(k);
        if (e.a < 0 || e.a >= n)
            return bad(name + ": a out of range");
        if (e.b < 0 || e.b >= (e.b_fixed ? nf : n))
            return bad(name + (e.b_fixed ? ": b out of range of fixed points"
                                         : ": b out of range of unknowns"));
        if (!e.b_fixed && e.a == e.b)
            return bad(name + ": joins unknown " + std::to_string(e.a) + " to itself");
        if (!std::isfinite(e.length_mm) || !(e.length_mm > 0))
            return bad(name + ": length must be finite and > 0");
        ++degree[e.a];
        if (!e.b_fixed)
            ++degree[e.b];
    }
    for (size_t k = 0; k < p.bends.size(); ++k) {
        const OneViewBend& b = p.bends[k];
        const std::string name = "bend " + std::to_string(k);
        bool any_unknown = false;
        for (int q = 0; q < 3; ++q) {
            if (b.idx[q] < 0 || b.idx[q] >= (b.fixed[q] ? nf : n))
                return bad(name + ": end " + std::to_string(q) + " out of range");
            any_unknown = any_unknown || !b.fixed[q];
        }
        if (!any_unknown)
            return bad(name + ": has no unknown");
        if (!finite3(b.target_mm) || !std::isfinite(b.weight) || !(b.weight >= 0))
            return bad(name + ": target or weight not finite (weight must be >= 0)");
    }
    // A bend whose other two ends are fixed pins its unknown's depth by itself (its residual is
    // linear in that depth): with it one edge is enough.
    std::vector<uint8_t> pinned(size_t(n), 0);
    for (const OneViewBend& b : p.bends) {
        if (b.weight > 0 && int(b.fixed[0]) + int(b.fixed[1]) + int(b.fixed[2]) == 2) {
            for (int q = 0; q < 3; ++q)
                if (!b.fixed[q])
                    pinned[size_t(b.idx[q])] = 1;
        }
    }
    for (int i = 0; i < n; ++i)
        if (degree[i] < (pinned[size_t(i)] ? 1 : 2))
            return bad("unknown " + std::to_string(i) + " has " + std::to_string(degree[i]) +
                       " edge(s); its depth needs at least two, or one and a bend to two fixed"
                       " corners");
    return {};
}

}  // namespace

Result<std::vector<ViewRay>> rays_of(const StereoCalibration& calib, int view,
                                     const std::vector<cv::Point2f>& px) {
    if (view != 0 && view != 1)
        return make_error(Errc::invalid_argument, "ray_of: view must be 0 or 1");
    std::vector<cv::Point2d> pts;
    pts.reserve(px.size());
    for (size_t i = 0; i < px.size(); ++i) {
        if (!std::isfinite(px[i].x) || !std::isfinite(px[i].y))
            return make_error(Errc::invalid_argument,
                              "ray_of: pixel " + std::to_string(i) + " not finite");
        pts.emplace_back(px[i].x, px[i].y);
    }
    normalize_points(calib, view, pts);
    // x_view = R x_left + t: the centre is -R^T t, a view direction v maps to R^T v.
    const cv::Matx33d Rt = calib.rotation(view).t();
    const cv::Vec3d c = -(Rt * calib.translation_mm(view));
    std::vector<ViewRay> out(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) {
        const cv::Vec3d d = Rt * cv::Vec3d(pts[i].x, pts[i].y, 1.0);
        out[i] = ViewRay{cv::Point3d(c[0], c[1], c[2]), d / cv::norm(d)};
    }
    return out;
}

Result<ViewRay> ray_of(const StereoCalibration& calib, int view, cv::Point2f px) {
    auto r = rays_of(calib, view, std::vector<cv::Point2f>{px});
    if (!r)
        return r.error();
    return r.value()[0];
}

double depth_along(const ViewRay& ray, const cv::Point3d& point_mm) {
    const cv::Point3d v = point_mm - ray.origin_mm;
    const double dd = ray.dir.dot(ray.dir);
    return (v.x * ray.dir[0] + v.y * ray.dir[1] + v.z * ray.dir[2]) / dd;
}

Result<OneViewSolution> solve_one_view(const OneViewProblem& problem, const OneViewParams& params) {
    if (!(params.max_iterations >= 1) || !(params.tolerance_mm > 0) || !(params.max_step_mm > 0) ||
        !std::isfinite(params.tolerance_mm) || !std::isfinite(params.max_step_mm))
        return bad("params: max_iterations >= 1, tolerance_mm and max_step_mm finite and > 0");
    if (Status s = validate(problem); !s)
        return s.error();

    OneViewSolution sol;
    const int n = static_cast<int>(problem.unknowns.size());
    if (n == 0) {
        sol.converged = true;
        return sol;
    }

    Work w;
    w.n = n;
    w.edges = &problem.edges;
    w.bends = &problem.bends;
    w.origin.resize(n);
    w.dir.resize(n);
    std::vector<double> scale(n);  // |dir|: lambda = m / |dir|
    Eigen::VectorXd m(n);
    for (int i = 0; i < n; ++i) {
        const OneViewUnknown& u = problem.unknowns[i];
        scale[i] = cv::norm(u.ray.dir);
        w.origin[i] = eig(u.ray.origin_mm);
        w.dir[i] = eig(u.ray.dir) / scale[i];
        m[i] = u.lambda0 * scale[i];
    }
    w.fixed.reserve(problem.fixed_mm.size());
    for (const cv::Point3d& p : problem.fixed_mm)
        w.fixed.push_back(eig(p));

    Eigen::VectorXd g(n), step(n), trial(n);
    Eigen::MatrixXd H(n, n);
    Eigen::LLT<Eigen::MatrixXd> llt(n);
    double F = w.cost(m);

    for (int it = 0; it < params.max_iterations; ++it) {
        sol.iterations = it + 1;
        w.derivatives(m, g, H);

        // Newton step where H is positive definite (pivots clear of zero relative to its scale).
        const double hscale = std::max(H.diagonal().cwiseAbs().maxCoeff(), 1e-12);
        llt.compute(H);
        bool pd = llt.info() == Eigen::Success;
        if (pd) {
            const double min_pivot = llt.matrixLLT().diagonal().minCoeff();
            pd = min_pivot * min_pivot > 1e-12 * hscale;
        }
        if (pd) {
            step = -llt.solve(g);
        } else {
            // Not positive definite: shift H past its smallest eigenvalue so that the shifted
            // matrix's smallest eigenvalue is |lmin| (+ a floor), which keeps the step a descent
            // direction and turns negative curvature into a bounded move.
            Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(H);
            const double lmin = es.eigenvalues()[0];
            const double shift = std::max(0.0, -lmin) * 2 + 1e-6 * hscale;
            const Eigen::MatrixXd Hs = H + shift * Eigen::MatrixXd::Identity(n, n);
            step = -Hs.llt().solve(g);
            // On a saddle or a maximum (no gradient to follow), leave along the negative curvature.
            if (step.cwiseAbs().maxCoeff() < params.tolerance_mm && lmin < 0) {
                Eigen::VectorXd v = es.eigenvectors().col(0);
                const double gv = g.dot(v);
                if (gv > 0 || (gv == 0 && v.sum() < 0))
                    v = -v;
                step = v * params.max_step_mm;
            }
        }
        if (!step.allFinite())
            break;

        // Cap each depth's move; keep every depth above half its value (in front of the camera).
        const double biggest = step.cwiseAbs().maxCoeff();
        if (biggest > params.max_step_mm)
            step *= params.max_step_mm / biggest;
        double alpha = 1.0;
        for (int i = 0; i < n; ++i)
            if (step[i] < 0)
                alpha = std::min(alpha, 0.5 * m[i] / -step[i]);

        // Backtracking (Armijo): accept the first step that lowers F enough.
        const double slope = g.dot(step);
        bool accepted = false;
        double F_trial = F;
        for (int k = 0; k < 40; ++k, alpha *= 0.5) {
            trial = m + alpha * step;
            F_trial = w.cost(trial);
            if (F_trial <= F + 1e-4 * alpha * slope) {
                accepted = true;
                break;
            }
        }
        const double full_step = step.cwiseAbs().maxCoeff();
        if (!accepted) {
            // Nothing lowers F: at the floor of rounding (a minimum if H is positive definite and
            // the step was already below tolerance), or stuck.
            sol.converged = pd && full_step < params.tolerance_mm;
            break;
        }
        m = trial;
        F = F_trial;
        // Judged on the full Newton step, not a cut-back one (which is short far from a minimum).
        if (pd && full_step < params.tolerance_mm) {
            sol.converged = true;
            break;
        }
    }

    sol.lambda.resize(n);
    sol.points_mm.resize(n);
    for (int i = 0; i < n; ++i) {
        sol.lambda[i] = m[i] / scale[i];
        const Eigen::Vector3d q = w.point(m, i);
        sol.points_mm[i] = cv::Point3d(q.x(), q.y(), q.z());
    }
    double sum2 = 0;
    for (const OneViewEdge& e : problem.edges) {
        const double r = (w.point(m, e.a) - w.other(m, e)).norm() - e.length_mm;
        sum2 += r * r;
        sol.max_residual_mm = std::max(sol.max_residual_mm, std::abs(r));
    }
    sol.rms_residual_mm = std::sqrt(sum2 / static_cast<double>(problem.edges.size()));
    return sol;
}

}  // namespace skincap::core
