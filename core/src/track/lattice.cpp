// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/lattice.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <map>
#include <string>
#include <utility>

namespace skincap::core {
namespace {

constexpr int kNeighbours = 12;  // nearest points considered per corner
const std::array<cv::Point2i, 4> kDirs = {cv::Point2i{1, 0}, {0, 1}, {-1, 0}, {0, -1}};

float norm(cv::Point2f p) {
    return std::sqrt(p.x * p.x + p.y * p.y);
}
float cross(cv::Point2f a, cv::Point2f b) {
    return a.x * b.y - a.y * b.x;
}

struct Knn {
    std::vector<std::array<int32_t, kNeighbours>> idx;
    std::vector<int> count;
};

// Brute force: initialisation runs once per rest pose on a few thousand corners.
Knn nearest(const std::vector<LatticePoint>& pts, const LatticeParams& prm) {
    const size_t n = pts.size();
    Knn k;
    k.idx.resize(n);
    k.count.assign(n, 0);
    std::vector<std::pair<float, int32_t>> d;
    d.reserve(n);
    for (size_t i = 0; i < n; ++i) {
        d.clear();
        for (size_t j = 0; j < n; ++j) {
            if (j == i)
                continue;
            const float dist = norm(pts[j].pos_px - pts[i].pos_px);
            if (dist >= prm.min_step_px && dist <= prm.max_step_px * 1.5f) {
                d.emplace_back(dist, int32_t(j));
            }
        }
        const size_t m = std::min<size_t>(kNeighbours, d.size());
        std::partial_sort(d.begin(), d.begin() + long(m), d.end());
        for (size_t q = 0; q < m; ++q)
            k.idx[i][q] = d[q].second;
        k.count[i] = int(m);
    }
    return k;
}

bool edge_polarity(const LatticePoint& a, const LatticePoint& b) {
    return a.polarity == 0 || b.polarity == 0 || a.polarity == -b.polarity;
}

// A seed is a corner whose four nearest edge-polarity neighbours form two opposite pairs: the local
// grid basis. Returns the basis (a = +u step, b = +v step) and a quality (lower is better).
bool seed_basis(const std::vector<LatticePoint>& pts, const Knn& knn, size_t i, cv::Point2f& a,
                cv::Point2f& b, float& quality) {
    std::vector<cv::Point2f> e;
    for (int q = 0; q < knn.count[i] && e.size() < 4; ++q) {
        const auto& p = pts[size_t(knn.idx[i][q])];
        if (edge_polarity(pts[i], p))
            e.push_back(p.pos_px - pts[i].pos_px);
    }
    if (e.size() < 4)
        return false;
    // Pair e[0] with whichever of the others is most opposite; the remaining two must be opposite.
    float best = 1e30f;
    int partner = -1;
    for (int j = 1; j < 4; ++j) {
        const float r = norm(e[0] + e[size_t(j)]) / std::max(norm(e[0]), norm(e[size_t(j)]));
        if (r < best)
            best = r, partner = j;
    }
    std::array<int, 2> rest{};
    int r = 0;
    for (int j = 1; j < 4; ++j)
        if (j != partner)
            rest[size_t(r++)] = j;
    const cv::Point2f c = e[size_t(rest[0])], d = e[size_t(rest[1])];
    const float other = norm(c + d) / std::max(norm(c), norm(d));
    if (best > 0.3f || other > 0.3f)
        return false;
    a = (e[0] - e[size_t(partner)]) * 0.5f;
    b = (c - d) * 0.5f;
    // The two axes must not be parallel.
    const float sin_angle = std::abs(cross(a, b)) / (norm(a) * norm(b));
    if (sin_angle < 0.3f)
        return false;
    // Right-handed on the image (y down): both views of one surface then share handedness, so the
    // stereo registration only has to consider rotations of the grid, not reflections.
    if (cross(a, b) < 0)
        b = -b;
    quality = best + other + (1.f - sin_angle);
    return true;
}

struct Grown {
    std::map<std::pair<int, int>, int32_t> cell;  // (u,v) -> point
    std::vector<cv::Point2i> uv_of;               // per point, valid where assigned[i]
    std::vector<char> assigned;
};

Grown grow(const std::vector<LatticePoint>& pts, const Knn& knn, size_t seed, cv::Point2f a0,
           cv::Point2f b0, const LatticeParams& prm) {
    Grown g;
    const size_t n = pts.size();
    g.uv_of.assign(n, {0, 0});
    g.assigned.assign(n, 0);
    // Local basis per assigned point (+u and +v steps), inherited from the point it was found from.
    std::vector<std::array<cv::Point2f, 2>> basis(n);
    auto at = [&](cv::Point2i uv) -> int32_t {
        auto it = g.cell.find({uv.x, uv.y});
        return it == g.cell.end() ? -1 : it->second;
    };
    auto assign = [&](size_t i, cv::Point2i uv, cv::Point2f a, cv::Point2f b) {
        g.cell[{uv.x, uv.y}] = int32_t(i);
        g.uv_of[i] = uv;
        g.assigned[i] = 1;
        basis[i] = {a, b};
    };
    std::deque<size_t> queue;
    assign(seed, {0, 0}, a0, b0);
    queue.push_back(seed);
    while (!queue.empty()) {
        const size_t c = queue.front();
        queue.pop_front();
        const cv::Point2i uv = g.uv_of[c];
        const cv::Point2f pc = pts[c].pos_px;
        for (size_t k = 0; k < 4; ++k) {
            const cv::Point2i d = kDirs[k];
            const cv::Point2i target = uv + d;
            if (at(target) >= 0)
                continue;
            // Predict the step: continue the line through the point behind (follows curvature and
            // stretch), else the parallel step of a side neighbour, else the inherited basis.
            cv::Point2f step;
            const int32_t back = at(uv - d);
            if (back >= 0) {
                step = pc - pts[size_t(back)].pos_px;
                const int32_t back2 = at(uv - d - d);
                if (back2 >= 0) {
                    const cv::Point2f prev = pts[size_t(back)].pos_px - pts[size_t(back2)].pos_px;
                    step += 0.5f * (step - prev);  // half the change of step: damped curvature
                }
            } else {
                const cv::Point2i side = {d.y, d.x};
                int32_t m = at(uv + side), m2 = at(uv + side + d);
                if (m < 0 || m2 < 0)
                    m = at(uv - side), m2 = at(uv - side + d);
                if (m >= 0 && m2 >= 0) {
                    step = pts[size_t(m2)].pos_px - pts[size_t(m)].pos_px;
                } else {
                    const cv::Point2f ua = basis[c][0], vb = basis[c][1];
                    step = d.x != 0 ? ua * float(d.x) : vb * float(d.y);
                }
            }
            const float len = norm(step);
            if (len < prm.min_step_px || len > prm.max_step_px)
                continue;
            const cv::Point2f pred = pc + step;
            const float radius = prm.match_tolerance * len;
            int32_t best = -1;
            float best_d = radius;
            for (int q = 0; q < knn.count[c]; ++q) {
                const int32_t j = knn.idx[c][size_t(q)];
                const float dist = norm(pts[size_t(j)].pos_px - pred);
                if (dist < best_d && edge_polarity(pts[c], pts[size_t(j)]))
                    best_d = dist, best = j;
            }
            if (best < 0 || g.assigned[size_t(best)])
                continue;  // nothing there, or already linked
            cv::Point2f na = basis[c][0], nb = basis[c][1];
            const cv::Point2f found = pts[size_t(best)].pos_px - pc;
            if (d.x != 0)
                na = found * float(d.x);
            else
                nb = found * float(d.y);
            assign(size_t(best), target, na, nb);
            queue.push_back(size_t(best));
        }
    }
    return g;
}

}  // namespace

int32_t Lattice::find(cv::Point2i q) const {
    for (size_t i = 0; i < uv.size(); ++i)
        if (uv[i] == q)
            return int32_t(i);
    return -1;
}

Result<Lattice> build_lattice(const std::vector<LatticePoint>& pts, const LatticeParams& prm) {
    if (pts.size() < prm.min_corners) {
        return make_error(Errc::not_found,
                          "no fabric: " + std::to_string(pts.size()) +
                              " corners detected, at least " + std::to_string(prm.min_corners) +
                              " needed",
                          int(RestFailure::no_fabric));
    }
    const Knn knn = nearest(pts, prm);
    // Seeds ranked by how regular their neighbourhood is, preferring the middle of the points.
    cv::Point2f centroid(0, 0);
    for (const auto& p : pts)
        centroid += p.pos_px;
    centroid *= 1.f / float(pts.size());
    struct Seed {
        float score;
        size_t i;
        cv::Point2f a, b;
    };
    std::vector<Seed> seeds;
    for (size_t i = 0; i < pts.size(); ++i) {
        cv::Point2f a, b;
        float q = 0;
        if (seed_basis(pts, knn, i, a, b, q)) {
            const float off = norm(pts[i].pos_px - centroid) / std::max(1.f, norm(a));
            seeds.push_back({q + 0.02f * off, i, a, b});
        }
    }
    if (seeds.empty())
        return make_error(Errc::not_found, "no fabric: no corner has a regular 4-neighbourhood",
                          int(RestFailure::no_fabric));
    std::sort(seeds.begin(), seeds.end(),
              [](const Seed& x, const Seed& y) { return x.score < y.score; });

    // Grow from a few seeds and keep the largest lattice: one bad seed (clutter) cannot decide.
    Grown best;
    size_t best_count = 0;
    const size_t tries = std::min<size_t>(5, seeds.size());
    for (size_t s = 0; s < tries; ++s) {
        Grown g = grow(pts, knn, seeds[s].i, seeds[s].a, seeds[s].b, prm);
        if (g.cell.size() > best_count)
            best_count = g.cell.size(), best = std::move(g);
        if (best_count * 2 > pts.size())
            break;  // already most of the points
    }
    if (best_count < prm.min_corners) {
        return make_error(Errc::not_found,
                          "no fabric: only " + std::to_string(best_count) +
                              " corners link into a grid, at least " +
                              std::to_string(prm.min_corners) + " needed",
                          int(RestFailure::too_few_corners));
    }
    // Keep only corners that belong to a whole square (all four corners linked). A clutter point
    // that happened to lie where the grid predicted a corner beyond the fabric's edge hangs off
    // the grid by one link and is dropped; repeat until no more fall away.
    for (bool changed = true; changed;) {
        changed = false;
        for (auto it = best.cell.begin(); it != best.cell.end();) {
            const int u = it->first.first, v = it->first.second;
            auto has = [&](int du, int dv) { return best.cell.count({u + du, v + dv}) > 0; };
            bool in_square = false;
            for (int su : {-1, 1})
                for (int sv : {-1, 1})
                    in_square = in_square || (has(su, 0) && has(0, sv) && has(su, sv));
            if (!in_square) {
                it = best.cell.erase(it);
                changed = true;
            } else {
                ++it;
            }
        }
    }
    if (best.cell.size() < prm.min_corners) {
        return make_error(Errc::not_found,
                          "no fabric: only " + std::to_string(best.cell.size()) +
                              " corners form whole squares, at least " +
                              std::to_string(prm.min_corners) + " needed",
                          int(RestFailure::too_few_corners));
    }
    Lattice out;
    for (const auto& [uv, i] : best.cell) {
        out.uv.push_back({uv.first, uv.second});
        out.point.push_back(i);
        out.pos_px.push_back(pts[size_t(i)].pos_px);
    }
    out.rejected = pts.size() - out.uv.size();
    return out;
}

}  // namespace skincap::core
