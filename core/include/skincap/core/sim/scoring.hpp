// SPDX-License-Identifier: Apache-2.0
// Scores a reconstruction against the simulator's ground truth. The model's grid coordinates are
// mapped onto the ground truth's once, at frame 0, by nearest neighbour; one rigid relabelling of
// the grid (rotation or reflection plus offset) is voted from that mapping and kept for the whole
// take, so a vertex that drifts to a neighbouring corner, or joins with the wrong (u,v), is an
// identity error. On a closed sleeve (ScorerOptions::around_squares = N > 0) the truth's v wraps:
// a model vertex's v is taken modulo N into the truth's range, and two vertices that stand for one
// truth corner (a lattice that grew around the sleeve without closing on itself) are identity
// errors but one (one in state 0 first, then the nearest).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "skincap/core/base/ground_truth.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

struct StateScore {
    uint64_t count = 0;  // vertex-frames in this state that have a ground-truth corner
    double rmse_mm = 0;
    double max_mm = 0;
    double mean_mm = 0;
};

// Coverage of one band of viewing angles (GroundTruthCorner::angle_deg, the larger of the two
// views) over the corners the geometry shows in both views (GroundTruthCorner::seen), whether the
// model knows them or not: what an animator gets of the visible suit.
struct AngleBin {
    double lo_deg = 0, hi_deg = 0;  // (lo, hi]; the first bin includes 0
    uint64_t visible = 0;           // corner-frames seen in both views in this band
    uint64_t reported = 0;          // of those, reported measured (state 0 or 1)
    uint64_t state0 = 0;            // of those, reported in state 0
    uint64_t frames = 0;            // frames with at least one such corner
    double share_sum = 0;           // sum over those frames of the frame's reported share
    // The worst frame's reported share, over frames with at least kWorstMinCorners in the band;
    // 1 if there is none.
    double worst = 1;
    uint64_t worst_frame = 0;
    uint64_t state0_scored = 0;  // state-0 vertices of corners in the band, with their error
    double state0_sum2_mm2 = 0;
    // Of visible, the corner-frames whose four squares reach 8 px from the corner in both images
    // (GroundTruthCorner::vis_*: an X a ring detector can see; at a grazing angle the squares
    // beyond the corner shrink under that), and of those, the ones reported.
    uint64_t whole_x = 0, whole_x_reported = 0;
    static constexpr uint64_t kWorstMinCorners = 1;
    double mean_share() const { return frames ? share_sum / double(frames) : 1; }
    double state0_share() const { return visible ? double(state0) / double(visible) : 1; }
    double whole_x_share() const { return visible ? double(whole_x) / double(visible) : 1; }
    double whole_x_reported_share() const {
        return whole_x ? double(whole_x_reported) / double(whole_x) : 1;
    }
    double rmse_mm() const {
        return state0_scored ? std::sqrt(state0_sum2_mm2 / double(state0_scored)) : 0;
    }
};

// The estimates (state 1 one view, state 2 interpolated) by the viewing angle of the corner they
// stand for (the larger of the two views, seen or not): <=60, 60-75, beyond 75 degrees.
struct EstimateBin {
    double hi_deg = 0;  // up to and including; from the previous bin's; the last takes the rest
    std::array<uint64_t, 2> count{};  // vertex-frames in state 1, state 2
    std::array<double, 2> sum2_mm2{};
    double rmse_mm(int state) const {
        const size_t k = size_t(state - 1);
        return count[k] ? std::sqrt(sum2_mm2[k] / double(count[k])) : 0;
    }
};

struct ScoreSummary {
    uint64_t frames = 0;
    std::array<StateScore, kVertexStateCount> state;
    // Corners visible in both views and known to the model, reported in state 0: fraction.
    uint64_t visible_known = 0, visible_known_state0 = 0;
    double coverage() const {
        return visible_known ? double(visible_known_state0) / double(visible_known) : 0;
    }
    // Vertex-frames in state 0 whose position is nearest another corner, and vertex-frames in any
    // state that stand for a truth corner another vertex stands for too, one in state 0 before
    // others, then the nearest (a duplicate: all but that one; each counted once a frame).
    uint64_t identity_errors = 0;
    uint64_t identity_vertices = 0;  // distinct vertices that ever had one
    uint64_t unmapped_vertices = 0;  // vertices whose (u,v) has no ground-truth corner
    int grid_transform = 0;          // 0..7: rotation k (0..3), +4 if reflected
    // Re-acquisition (paper 6.5): a corner known to the model that comes back into both views
    // after at least one frame out of one or both; its delay is the frames from the first frame
    // it is visible in both views again to the first frame it is reported in state 0 (0: at once).
    uint64_t reacquired = 0;       // episodes that ended in state 0
    uint64_t reacq_pending = 0;    // episodes still waiting at the last frame scored
    uint64_t reacq_abandoned = 0;  // hidden again before being reported in state 0
    uint64_t reacq_delay_sum = 0, reacq_delay_max = 0;  // [frames], over `reacquired`
    uint64_t reacq_longest_hidden = 0;  // [frames] the longest absence that ended in state 0
    double reacq_delay_mean() const {
        return reacquired ? double(reacq_delay_sum) / double(reacquired) : 0;
    }
    // Coverage by viewing angle: <=45, 45-60, 60-70, 70-75 degrees, and <=60 (the first two).
    static constexpr int kAngleBins = 5;
    std::array<AngleBin, kAngleBins> by_angle;
    static constexpr int kEstimateBins = 3;
    std::array<EstimateBin, kEstimateBins> estimates_by_angle;
    // Join delay: a corner that becomes seen in both views at <= 60 degrees waits until it is
    // first reported (state 0 or 1); the frames it waited (0: reported in that same frame). One
    // that is never reported before it leaves, or before the take ends, counts the frames it
    // waited and is `join_never` too.
    uint64_t join_corners = 0, join_delay_sum = 0, join_delay_max = 0, join_never = 0;
    double join_delay_mean() const {
        return join_corners ? double(join_delay_sum) / double(join_corners) : 0;
    }
};

struct ScorerOptions {
    // Squares around a closed sleeve (FabricInfo::around_squares): the truth's v wraps with this
    // period, its range [-N/2, N/2) (SuitScene::ground_truth). 0: an open suit, no wrap.
    int around_squares = 0;
    // Keep every corner seen in both views within kSeenMaxAngleDeg that the model did not report
    // (Scorer::misses): where a tracker leaves the visible suit unreported, to look at.
    bool keep_misses = false;
    // Keep the error of every vertex in state 0 or 1 that stands for a truth corner
    // (Scorer::errors): how precision follows the viewing angle, to look at.
    bool keep_errors = false;
};

// The error of one measured vertex (state 0 or 1) against the truth corner it stands for.
struct ScoreError {
    uint64_t frame = 0;
    int u = 0, v = 0;              // the truth's grid coordinates
    int model_u = 0, model_v = 0;  // the model's (MeshTopology::grid_uv)
    double angle_deg[2] = {0, 0};  // left, right view (NaN: unknown)
    bool seen = false;             // seen in both views (GroundTruthCorner::seen)
    VertexState state = VertexState::triangulated;
    double error_mm = 0;
};

// A corner seen in both views that the model did not report in that frame.
struct ScoreMiss {
    uint64_t frame = 0;
    int u = 0, v = 0;                       // the truth's grid coordinates
    double angle_deg = 0;                   // the larger of the two views'
    VertexState state = VertexState::lost;  // the model's (lost: no vertex stands for it)
};

class Scorer {
  public:
    Scorer() = default;
    explicit Scorer(const ScorerOptions& options) : options_(options) {}
    // Frame 0: mapping and relabelling. Fails if the reconstruction and the truth share no corners.
    Status begin(const MeshFrame& frame0, const std::vector<GroundTruthCorner>& gt0);
    void add(const MeshFrame& frame, const std::vector<GroundTruthCorner>& gt);
    // The summary, with the join episodes still waiting at the last frame added in (as waited).
    ScoreSummary summary() const;
    // The ground-truth grid coordinates a model vertex stands for (after begin()).
    cv::Point2i to_truth(cv::Point2i uv) const;
    // With ScorerOptions::keep_misses, in frame order (frame 0 included).
    const std::vector<ScoreMiss>& misses() const { return misses_; }
    // With ScorerOptions::keep_errors, in frame order (frame 0 included).
    const std::vector<ScoreError>& errors() const { return errors_; }

  private:
    cv::Point2i wrap(cv::Point2i tuv) const;  // v into the truth's range on a closed sleeve

    ScorerOptions options_;
    int transform_ = 0;
    cv::Point2i offset_{0, 0};
    ScoreSummary s_;
    std::array<double, kVertexStateCount> sum2_{}, sum_{};
    std::vector<uint8_t> had_identity_error_;
    struct Episode {
        bool seen_before = false;  // visible in both views at some earlier frame
        bool hidden = false;       // out of both views since then (a re-acquisition is due)
        bool waiting = false;      // visible again, not yet in state 0
        uint64_t since = 0;        // frame it became visible again
        uint64_t hidden_from = 0;  // first frame of the absence
        uint64_t hidden_for = 0;   // length of the last absence [frames]
    };
    std::unordered_map<int64_t, Episode> episodes_;  // by truth (u,v)
    struct Join {
        bool waiting = false;
        bool qualified = false;  // seen in both views at <= 60 degrees in the last frame
        uint64_t since = 0;
    };
    std::unordered_map<int64_t, Join> joins_;  // by truth (u,v)
    std::vector<ScoreMiss> misses_;
    std::vector<ScoreError> errors_;
};

}  // namespace skincap::core
