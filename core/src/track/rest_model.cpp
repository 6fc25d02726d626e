// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/rest_model.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <tuple>
#include <unordered_map>

#include "skincap/core/track/triangulation.hpp"

namespace skincap::core {
namespace {

cv::Point2i rot(int k, cv::Point2i p) {
    for (int i = 0; i < (k & 3); ++i)
        p = {-p.y, p.x};
    return p;
}

int64_t key(cv::Point2i p) {
    return (int64_t(p.x) << 32) ^ uint32_t(p.y);
}

struct ViewLattice {
    Lattice lattice;
    std::vector<cv::Point2d> norm;  // undistorted normalised coordinates per lattice corner
    std::vector<int8_t> polarity;
    std::unordered_map<int64_t, int32_t> index;
};

struct Candidate {
    int rotation = 0;
    cv::Point2i offset;
    double score = 0;
    size_t matched = 0;
    std::vector<int32_t> right_of;  // per left lattice corner: right lattice corner, or -1
    std::vector<cv::Point3f> pos_mm;
};

std::string view_name(int v) {
    return v == 0 ? "left view" : "right view";
}

}  // namespace

void edge_statistics(const MeshTopology& topo, const std::vector<cv::Point3f>& pos,
                     const std::vector<uint8_t>& valid, double& mu, double& sigma) {
    std::vector<double> D;
    D.reserve(topo.vertex_count());
    for (size_t i = 0; i < topo.vertex_count(); ++i) {
        if (!valid[i])
            continue;
        double sum = 0;
        int n = 0;
        for (int32_t j : topo.neighbours[i]) {
            if (j < 0 || !valid[size_t(j)])
                continue;
            sum += cv::norm(pos[i] - pos[size_t(j)]);
            ++n;
        }
        if (n > 0)
            D.push_back(sum / n);
    }
    mu = sigma = 0;
    if (D.empty())
        return;
    for (double d : D)
        mu += d;
    mu /= double(D.size());
    for (double d : D)
        sigma += (d - mu) * (d - mu);
    sigma = std::sqrt(sigma / double(D.size()));
}

Result<RestModel> build_rest_model(const std::array<std::vector<LatticePoint>, 2>& corners,
                                   const StereoCalibration& calib, double square_mm,
                                   const RestParams& prm, RestDiagnostics* diag) {
    if (!(square_mm > 0))
        return make_error(Errc::invalid_argument, "square_mm must be positive");
    RestDiagnostics local;
    RestDiagnostics& d = diag ? *diag : local;
    std::array<ViewLattice, 2> views;
    for (int v = 0; v < 2; ++v) {
        d.corners[v] = corners[size_t(v)].size();
        auto lat = build_lattice(corners[size_t(v)], prm.lattice);
        if (!lat)
            return make_error(lat.error().code, view_name(v) + ": " + lat.error().message,
                              lat.error().detail);
        ViewLattice& vl = views[size_t(v)];
        vl.lattice = std::move(*lat);
        d.lattice[v] = vl.lattice.uv.size();
        vl.norm.assign(vl.lattice.pos_px.begin(), vl.lattice.pos_px.end());
        normalize_points(calib, v, vl.norm);
        for (size_t i = 0; i < vl.lattice.uv.size(); ++i) {
            vl.polarity.push_back(corners[size_t(v)][size_t(vl.lattice.point[i])].polarity);
            vl.index[key(vl.lattice.uv[i])] = int32_t(i);
        }
    }
    const ViewLattice& L = views[0];
    const ViewLattice& R = views[1];

    // Essential matrix in normalised coordinates: x_r^T E x_l = 0; distances scaled to right px.
    const cv::Vec3d t = calib.T_mm;
    const cv::Matx33d tx(0, -t[2], t[1], t[2], 0, -t[0], -t[1], t[0], 0);
    const cv::Matx33d E = tx * calib.R;
    const double f_right = 0.5 * (calib.M2(0, 0) + calib.M2(1, 1));
    auto epipolar_px = [&](size_t li, size_t ri) {
        const cv::Vec3d xl(L.norm[li].x, L.norm[li].y, 1), xr(R.norm[ri].x, R.norm[ri].y, 1);
        const cv::Vec3d line = E * xl;
        const double n = std::hypot(line[0], line[1]);
        return n > 0 ? std::abs(line.dot(xr)) / n * f_right : 1e9;
    };
    auto polarity_ok = [&](size_t li, size_t ri) {
        return L.polarity[li] == 0 || R.polarity[ri] == 0 || L.polarity[li] == R.polarity[ri];
    };

    // Candidates from the epipolar lines of central left corners: the self-similar checker puts
    // several right corners on each line (paper 5.2); each match and grid rotation proposes an
    // offset between the lattices. Proposals are voted on, the best few scored in 3D.
    std::vector<size_t> central(L.lattice.uv.size());
    for (size_t i = 0; i < central.size(); ++i)
        central[i] = i;
    cv::Point2f c(0, 0);
    for (const auto& p : L.lattice.pos_px)
        c += p;
    c *= 1.f / float(L.lattice.pos_px.size());
    std::sort(central.begin(), central.end(), [&](size_t a, size_t b) {
        return cv::norm(L.lattice.pos_px[a] - c) < cv::norm(L.lattice.pos_px[b] - c);
    });
    central.resize(std::min<size_t>(central.size(), 12));
    std::map<std::tuple<int, int, int>, int> votes;
    for (size_t li : central) {
        for (size_t ri = 0; ri < R.lattice.uv.size(); ++ri) {
            if (epipolar_px(li, ri) > prm.max_epipolar_px || !polarity_ok(li, ri))
                continue;
            for (int r = 0; r < 4; ++r) {
                const cv::Point2i off = R.lattice.uv[ri] - rot(r, L.lattice.uv[li]);
                ++votes[{r, off.x, off.y}];
            }
        }
    }
    std::vector<std::pair<int, std::tuple<int, int, int>>> ranked;
    for (const auto& [k, n] : votes)
        ranked.push_back({n, k});
    std::sort(ranked.begin(), ranked.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    ranked.resize(std::min<size_t>(ranked.size(), 24));

    const NormalizedView nv[2] = {normalized_view(calib, 0), normalized_view(calib, 1)};
    std::vector<Candidate> scored;
    for (const auto& [n, k] : ranked) {
        Candidate cand;
        cand.rotation = std::get<0>(k);
        cand.offset = {std::get<1>(k), std::get<2>(k)};
        const size_t nl = L.lattice.uv.size();
        cand.right_of.assign(nl, -1);
        cand.pos_mm.assign(nl, {0, 0, 0});
        for (size_t li = 0; li < nl; ++li) {
            auto it = R.index.find(key(rot(cand.rotation, L.lattice.uv[li]) + cand.offset));
            if (it == R.index.end())
                continue;
            const size_t ri = size_t(it->second);
            if (epipolar_px(li, ri) > prm.max_epipolar_px || !polarity_ok(li, ri))
                continue;
            const cv::Point2d x[2] = {L.norm[li], R.norm[ri]};
            cv::Point3d X;
            if (!triangulate_dlt(nv, x, 2, X))
                continue;
            cand.right_of[li] = int32_t(ri);
            cand.pos_mm[li] = cv::Point3f(X);
            ++cand.matched;
        }
        // Edges that fit the fabric: a soft count, so the right offset wins by edge lengths near
        // square_mm while the others (depth off by two or more squares of disparity) score low.
        for (size_t li = 0; li < nl; ++li) {
            if (cand.right_of[li] < 0)
                continue;
            for (cv::Point2i step : {cv::Point2i{1, 0}, cv::Point2i{0, 1}}) {
                auto it = L.index.find(key(L.lattice.uv[li] + step));
                if (it == L.index.end() || cand.right_of[size_t(it->second)] < 0)
                    continue;
                const double len = cv::norm(cand.pos_mm[li] - cand.pos_mm[size_t(it->second)]);
                const double lr = std::log(len / square_mm) / prm.edge_tolerance;
                cand.score += std::exp(-0.5 * lr * lr * 9.0);  // tolerance = 3 sigma
            }
        }
        scored.push_back(std::move(cand));
    }
    d.candidates = scored.size();
    if (scored.empty()) {
        return make_error(Errc::not_found,
                          "stereo registration failed: no corner of the left lattice has a match "
                          "on its epipolar line in the right view (check calib.yml)",
                          int(RestFailure::registration_failed));
    }
    std::sort(scored.begin(), scored.end(),
              [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
    const Candidate& best = scored[0];
    d.best_score = best.score;
    d.runner_up_score = scored.size() > 1 ? scored[1].score : 0;
    const size_t edges_possible = 2 * best.matched;
    if (best.matched < prm.lattice.min_corners ||
        best.score < prm.min_fit_fraction * 0.5 * double(edges_possible)) {
        return make_error(Errc::not_found,
                          "stereo registration failed: " + std::to_string(best.matched) +
                              " corners matched, their edges do not fit " +
                              std::to_string(square_mm) + " mm squares (fabric.yml square_mm?)",
                          int(RestFailure::registration_failed));
    }
    if (d.runner_up_score > prm.ambiguity_ratio * best.score) {
        return make_error(Errc::unavailable,
                          "stereo registration ambiguous: two lattice offsets fit the fabric "
                          "almost equally (scores " +
                              std::to_string(best.score) + " and " +
                              std::to_string(d.runner_up_score) + ")",
                          int(RestFailure::registration_ambiguous));
    }

    RestModel m;
    m.square_mm = square_mm;
    m.right_rotation = best.rotation;
    m.right_offset = best.offset;
    std::vector<cv::Point2i> uv;
    std::vector<double> epi;
    for (size_t li = 0; li < L.lattice.uv.size(); ++li) {
        const int32_t ri = best.right_of[li];
        if (ri < 0)
            continue;
        uv.push_back(L.lattice.uv[li]);
        m.rest_pos_mm.push_back(best.pos_mm[li]);
        m.rest_px[0].push_back(L.lattice.pos_px[li]);
        m.rest_px[1].push_back(R.lattice.pos_px[size_t(ri)]);
        m.polarity[0].push_back(L.polarity[li]);
        m.polarity[1].push_back(R.polarity[size_t(ri)]);
        epi.push_back(epipolar_px(li, size_t(ri)));
    }
    std::nth_element(epi.begin(), epi.begin() + long(epi.size() / 2), epi.end());
    d.median_epipolar_px = epi[epi.size() / 2];
    auto topo = std::make_shared<MeshTopology>(MeshTopology::from_grid(std::move(uv)));
    edge_statistics(*topo, m.rest_pos_mm, std::vector<uint8_t>(topo->vertex_count(), 1), m.mu_mm,
                    m.sigma_mm);
    m.topology = std::move(topo);
    return m;
}

Status close_around(RestModel& model, int around_squares) {
    if (around_squares == 0)
        return {};
    if (around_squares < kMinGridPeriod || !model.topology)
        return make_error(Errc::invalid_argument,
                          "fabric around_squares " + std::to_string(around_squares) +
                              ": must be 0 (open) or at least " + std::to_string(kMinGridPeriod));
    const MeshTopology& T = *model.topology;
    const auto& X = model.rest_pos_mm;
    // Mean turn of the grid lines along each axis: the angle between consecutive edges.
    double turn[2] = {0, 0};
    size_t count[2] = {0, 0};
    int lo[2] = {0, 0}, hi[2] = {0, 0};
    for (size_t i = 0; i < T.vertex_count(); ++i) {
        for (int a = 0; a < 2; ++a) {
            const int c = a == 0 ? T.grid_uv[i].x : T.grid_uv[i].y;
            lo[a] = i == 0 ? c : std::min(lo[a], c);
            hi[a] = i == 0 ? c : std::max(hi[a], c);
            const int32_t f = T.neighbours[i][size_t(a)], b = T.neighbours[i][size_t(a + 2)];
            if (f < 0 || b < 0)
                continue;
            const cv::Point3d e1 = cv::Point3d(X[i] - X[size_t(b)]);
            const cv::Point3d e2 = cv::Point3d(X[size_t(f)] - X[i]);
            const double n = std::sqrt(e1.dot(e1) * e2.dot(e2));
            if (!(n > 0))
                continue;
            turn[a] += std::acos(std::clamp(e1.dot(e2) / n, -1.0, 1.0));
            ++count[a];
        }
    }
    if (count[0] == 0 || count[1] == 0)
        return make_error(Errc::invalid_argument,
                          "fabric around_squares: the rest lattice has no grid line of three "
                          "corners along each axis to tell which one goes around the sleeve");
    const double t0 = turn[0] / double(count[0]), t1 = turn[1] / double(count[1]);
    // On a sleeve the line around turns by square / radius (0.4 rad for 20 mm squares on a 45 mm
    // arm), the line along it by its bend: twice as much is a clear difference.
    const int axis = t0 > 2 * t1 ? 0 : t1 > 2 * t0 ? 1 : -1;
    if (axis < 0)
        return make_error(Errc::invalid_argument,
                          "fabric around_squares: the rest pose's grid lines turn alike along "
                          "both axes (" +
                              std::to_string(t0) + " and " + std::to_string(t1) +
                              " rad a square): which one goes around the sleeve is unclear");
    if (hi[axis] - lo[axis] + 1 > around_squares)
        return make_error(Errc::invalid_argument, "fabric around_squares " +
                                                      std::to_string(around_squares) +
                                                      ": the rest lattice spans " +
                                                      std::to_string(hi[axis] - lo[axis] + 1) +
                                                      " squares around, more than the sleeve has");
    // A sleeve of N squares around turns by 2 pi / N a square on average; the front the rest pose
    // sees may be flatter or rounder than the whole (an arm is not a cylinder), so only a period
    // far from what the lines say is refused: a wrong fabric.yml would merge different corners.
    const double turn_rad = axis == 0 ? t0 : t1;
    const double around_est = 2.0 * 3.14159265358979323846 / turn_rad;
    if (!(around_squares >= 0.6 * around_est && around_squares <= 1.6 * around_est))
        return make_error(Errc::invalid_argument,
                          "fabric around_squares " + std::to_string(around_squares) +
                              ": does not fit the rest pose, whose grid lines around the sleeve "
                              "turn by " +
                              std::to_string(turn_rad) + " rad a square (about " +
                              std::to_string(int(std::lround(around_est))) + " squares around)");
    cv::Point2i period(0, 0);
    (axis == 0 ? period.x : period.y) = around_squares;
    std::vector<cv::Point2i> uv = T.grid_uv;
    model.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(std::move(uv), period));
    return {};
}

}  // namespace skincap::core
