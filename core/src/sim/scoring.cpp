// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/sim/scoring.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

namespace skincap::core {
namespace {

int64_t key(cv::Point2i p) {
    return (int64_t(p.x) << 32) ^ uint32_t(p.y);
}

cv::Point2i apply(int t, cv::Point2i p) {
    if (t >= 4)
        p = {p.x, -p.y};
    for (int k = 0; k < (t & 3); ++k)
        p = {-p.y, p.x};
    return p;
}

std::unordered_map<int64_t, size_t> index_of(const std::vector<GroundTruthCorner>& gt) {
    std::unordered_map<int64_t, size_t> m;
    for (size_t i = 0; i < gt.size(); ++i)
        m[key({gt[i].u, gt[i].v})] = i;
    return m;
}

double d3(const cv::Point3f& a, const cv::Point3d& b) {
    return cv::norm(cv::Point3d(a) - b);
}

}  // namespace

ScoreSummary Scorer::summary() const {
    ScoreSummary s = s_;
    for (const auto& [k, j] : joins_) {
        if (!j.waiting)
            continue;
        const uint64_t d = s_.frames - j.since;
        ++s.join_corners, ++s.join_never;
        s.join_delay_sum += d;
        s.join_delay_max = std::max(s.join_delay_max, d);
    }
    return s;
}

cv::Point2i Scorer::wrap(cv::Point2i tuv) const {
    const int n = options_.around_squares;
    if (n <= 0)
        return tuv;
    const int lo = -(n / 2);  // the truth's range [-N/2, N/2)
    int v = (tuv.y - lo) % n;
    if (v < 0)
        v += n;
    return {tuv.x, v + lo};
}

cv::Point2i Scorer::to_truth(cv::Point2i uv) const {
    return wrap(apply(transform_, uv) + offset_);
}

Status Scorer::begin(const MeshFrame& f0, const std::vector<GroundTruthCorner>& gt0) {
    if (!f0.topology || gt0.empty())
        return make_error(Errc::invalid_argument, "scorer: empty frame 0 or truth");
    // Nearest truth corner of every state-0 vertex at frame 0, then a vote for the relabelling.
    std::map<std::tuple<int, int, int>, int> votes;
    for (size_t i = 0; i < f0.pos_mm.size(); ++i) {
        if (f0.state[i] != VertexState::triangulated)
            continue;
        double best = 1e30;
        size_t bj = 0;
        for (size_t j = 0; j < gt0.size(); ++j) {
            const double d = d3(f0.pos_mm[i], gt0[j].pos_mm);
            if (d < best)
                best = d, bj = j;
        }
        for (int t = 0; t < 8; ++t) {
            // On a closed sleeve offsets N apart in v are one relabelling: one vote.
            const cv::Point2i off =
                wrap(cv::Point2i(gt0[bj].u, gt0[bj].v) - apply(t, f0.topology->grid_uv[i]));
            ++votes[{t, off.x, off.y}];
        }
    }
    if (votes.empty())
        return make_error(Errc::invalid_argument, "scorer: frame 0 has no state-0 vertex");
    int best_votes = 0;
    for (const auto& [k, n] : votes) {
        if (n > best_votes) {
            best_votes = n;
            transform_ = std::get<0>(k);
            offset_ = {std::get<1>(k), std::get<2>(k)};
        }
    }
    s_ = ScoreSummary{};
    s_.grid_transform = transform_;
    sum2_.fill(0);
    sum_.fill(0);
    had_identity_error_.clear();
    episodes_.clear();
    joins_.clear();
    misses_.clear();
    errors_.clear();
    constexpr double kBounds[ScoreSummary::kAngleBins][2] = {
        {0, 45}, {45, 60}, {60, 70}, {70, kSeenMaxAngleDeg}, {0, 60}};
    for (int b = 0; b < ScoreSummary::kAngleBins; ++b)
        s_.by_angle[size_t(b)].lo_deg = kBounds[b][0],
        s_.by_angle[size_t(b)].hi_deg = kBounds[b][1];
    constexpr double kEstimateUpTo[ScoreSummary::kEstimateBins] = {60, 75, 180};
    for (int b = 0; b < ScoreSummary::kEstimateBins; ++b)
        s_.estimates_by_angle[size_t(b)].hi_deg = kEstimateUpTo[b];
    add(f0, gt0);
    return {};
}

void Scorer::add(const MeshFrame& f, const std::vector<GroundTruthCorner>& gt) {
    ++s_.frames;
    const auto idx = index_of(gt);
    const MeshTopology& T = *f.topology;
    had_identity_error_.resize(T.vertex_count(), 0);
    // The vertex that stands for each truth corner: of several (a duplicate: on a closed sleeve a
    // lattice grown round without closing; or a grid that folded), a state-0 one before others,
    // then the nearest; the others are identity errors below.
    std::unordered_map<int64_t, size_t> vertex_of_truth;
    const auto better = [&](size_t a, size_t b, const GroundTruthCorner& g) {
        const bool a0 = f.state[a] == VertexState::triangulated;
        const bool b0 = f.state[b] == VertexState::triangulated;
        if (a0 != b0)
            return a0;
        const double da = d3(f.pos_mm[a], g.pos_mm), db = d3(f.pos_mm[b], g.pos_mm);
        return da < db || (da == db && a < b);
    };
    for (size_t i = 0; i < T.vertex_count(); ++i) {
        const cv::Point2i tuv = to_truth(T.grid_uv[i]);
        auto it = idx.find(key(tuv));
        if (it == idx.end())
            continue;
        auto [vt, fresh] = vertex_of_truth.try_emplace(key(tuv), i);
        if (!fresh && better(i, vt->second, gt[it->second]))
            vt->second = i;
    }
    s_.unmapped_vertices = 0;
    for (size_t i = 0; i < T.vertex_count(); ++i) {
        const cv::Point2i tuv = to_truth(T.grid_uv[i]);
        auto it = idx.find(key(tuv));
        if (it == idx.end()) {
            ++s_.unmapped_vertices;
            continue;
        }
        const bool duplicate = vertex_of_truth.at(key(tuv)) != i;
        const size_t si = size_t(f.state[i]);
        const double e = d3(f.pos_mm[i], gt[it->second].pos_mm);
        StateScore& st = s_.state[si];
        ++st.count;
        sum2_[si] += e * e;
        sum_[si] += e;
        st.max_mm = std::max(st.max_mm, e);
        st.rmse_mm = std::sqrt(sum2_[si] / double(st.count));
        st.mean_mm = sum_[si] / double(st.count);
        if (options_.keep_errors && si <= 1 && !duplicate) {
            const GroundTruthCorner& g = gt[it->second];
            errors_.push_back({s_.frames - 1,
                               g.u,
                               g.v,
                               T.grid_uv[i].x,
                               T.grid_uv[i].y,
                               {g.angle_deg[0], g.angle_deg[1]},
                               g.seen[0] && g.seen[1],
                               f.state[i],
                               e});
        }
        if (f.state[i] == VertexState::one_view || f.state[i] == VertexState::interpolated) {
            const GroundTruthCorner& g = gt[it->second];
            const double a = std::max(g.angle_deg[0], g.angle_deg[1]);  // NaN: unknown, last bin
            int b = 0;
            while (b < ScoreSummary::kEstimateBins - 1 &&
                   !(a <= s_.estimates_by_angle[size_t(b)].hi_deg))
                ++b;
            EstimateBin& eb = s_.estimates_by_angle[size_t(b)];
            ++eb.count[si - 1];
            eb.sum2_mm2[si - 1] += e * e;
        }
        // Identity: a duplicate, in whatever state (the lattice holds the corner twice, e.g. a
        // column grown round the sleeve while the old one is interpolated behind it); or, in state
        // 0, another truth corner nearer than the one this vertex stands for (the four grid
        // neighbours are the only candidates a tracker can drift to). Once per vertex-frame.
        bool wrong = duplicate;
        for (cv::Point2i d : {cv::Point2i{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
            if (wrong || f.state[i] != VertexState::triangulated)
                break;
            auto jt = idx.find(key(wrap(tuv + d)));
            wrong = jt != idx.end() && d3(f.pos_mm[i], gt[jt->second].pos_mm) < e;
        }
        if (wrong) {
            ++s_.identity_errors;
            if (!had_identity_error_[i])
                had_identity_error_[i] = 1, ++s_.identity_vertices;
        }
    }
    const uint64_t frame = s_.frames - 1;
    for (const auto& g : gt) {
        auto it = vertex_of_truth.find(key({g.u, g.v}));
        if (it == vertex_of_truth.end())
            continue;  // not known to the model
        const bool both = g.vis_left && g.vis_right;
        const bool state0 = f.state[it->second] == VertexState::triangulated;
        Episode& ep = episodes_[key({g.u, g.v})];
        if (!both) {
            if (ep.waiting)
                ++s_.reacq_abandoned, ep.waiting = false;
            if (ep.seen_before && !ep.hidden)
                ep.hidden_from = frame;
            ep.hidden = ep.seen_before;
            continue;
        }
        if (ep.hidden) {
            ep.hidden = false;
            ep.waiting = true;
            ep.since = frame;
            ep.hidden_for = frame - ep.hidden_from;
        }
        ep.seen_before = true;
        if (ep.waiting && state0) {
            const uint64_t d = frame - ep.since;
            ++s_.reacquired;
            s_.reacq_delay_sum += d;
            s_.reacq_delay_max = std::max(s_.reacq_delay_max, d);
            s_.reacq_longest_hidden = std::max(s_.reacq_longest_hidden, ep.hidden_for);
            ep.waiting = false;
        }
        ++s_.visible_known;
        if (state0)
            ++s_.visible_known_state0;
    }
    s_.reacq_pending = 0;
    for (const auto& [k, ep] : episodes_)
        s_.reacq_pending += ep.waiting;

    // Coverage by viewing angle and the join delay, over every corner the geometry shows in both
    // views (known to the model or not).
    std::array<uint64_t, ScoreSummary::kAngleBins> vis{}, rep{};
    for (const auto& g : gt) {
        const double a = std::max(g.angle_deg[0], g.angle_deg[1]);
        const bool seen = g.seen[0] && g.seen[1] && std::isfinite(a);
        auto it = vertex_of_truth.find(key({g.u, g.v}));
        const VertexState st =
            it == vertex_of_truth.end() ? VertexState::lost : f.state[it->second];
        const bool reported = st == VertexState::triangulated || st == VertexState::one_view;
        if (seen && !reported && options_.keep_misses && a <= kSeenMaxAngleDeg)
            misses_.push_back({frame, g.u, g.v, a, st});
        if (seen) {
            for (int b = 0; b < ScoreSummary::kAngleBins; ++b) {
                AngleBin& bin = s_.by_angle[size_t(b)];
                if (!(a <= bin.hi_deg && (a > bin.lo_deg || bin.lo_deg == 0)))
                    continue;
                ++vis[size_t(b)], ++bin.visible;
                rep[size_t(b)] += reported;
                bin.reported += reported;
                if (g.vis_left && g.vis_right)
                    ++bin.whole_x, bin.whole_x_reported += reported;
                if (st == VertexState::triangulated) {
                    ++bin.state0;
                    ++bin.state0_scored;
                    const double e = d3(f.pos_mm[it->second], g.pos_mm);
                    bin.state0_sum2_mm2 += e * e;
                }
            }
        }
        const bool qualifies = seen && a <= 60.0;
        Join& j = joins_[key({g.u, g.v})];
        if (qualifies && !j.qualified && !j.waiting && !reported)
            j.waiting = true, j.since = frame;
        if (qualifies && !j.qualified && reported && !j.waiting)
            ++s_.join_corners;  // reported in the frame it became visible: delay 0
        if (j.waiting && reported) {
            const uint64_t d = frame - j.since;
            ++s_.join_corners;
            s_.join_delay_sum += d;
            s_.join_delay_max = std::max(s_.join_delay_max, d);
            j.waiting = false;
        } else if (j.waiting && !qualifies) {
            const uint64_t d = frame - j.since;  // left before it was ever reported
            ++s_.join_corners, ++s_.join_never;
            s_.join_delay_sum += d;
            s_.join_delay_max = std::max(s_.join_delay_max, d);
            j.waiting = false;
        }
        j.qualified = qualifies;
    }
    for (int b = 0; b < ScoreSummary::kAngleBins; ++b) {
        AngleBin& bin = s_.by_angle[size_t(b)];
        if (vis[size_t(b)] == 0)
            continue;
        const double share = double(rep[size_t(b)]) / double(vis[size_t(b)]);
        ++bin.frames;
        bin.share_sum += share;
        if (vis[size_t(b)] >= AngleBin::kWorstMinCorners && share < bin.worst)
            bin.worst = share, bin.worst_frame = frame;
    }
}

}  // namespace skincap::core
