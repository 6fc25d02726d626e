// SPDX-License-Identifier: Apache-2.0
// Scores a reconstruction against the simulator's ground truth. The model's grid coordinates are
// mapped onto the ground truth's once, at frame 0, by nearest neighbour; one rigid relabelling of
// the grid (rotation or reflection plus offset) is voted from that mapping and kept for the whole
// take, so a vertex that drifts to a neighbouring corner, or joins with the wrong (u,v), is an
// identity error.
#pragma once

#include <array>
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

struct ScoreSummary {
    uint64_t frames = 0;
    std::array<StateScore, kVertexStateCount> state;
    // Corners visible in both views and known to the model, reported in state 0: fraction.
    uint64_t visible_known = 0, visible_known_state0 = 0;
    double coverage() const {
        return visible_known ? double(visible_known_state0) / double(visible_known) : 0;
    }
    uint64_t identity_errors = 0;    // vertex-frames whose position is nearest another corner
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
};

class Scorer {
  public:
    // Frame 0: mapping and relabelling. Fails if the reconstruction and the truth share no corners.
    Status begin(const MeshFrame& frame0, const std::vector<GroundTruthCorner>& gt0);
    void add(const MeshFrame& frame, const std::vector<GroundTruthCorner>& gt);
    const ScoreSummary& summary() const { return s_; }
    // The ground-truth grid coordinates a model vertex stands for (after begin()).
    cv::Point2i to_truth(cv::Point2i uv) const;

  private:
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
};

}  // namespace skincap::core
