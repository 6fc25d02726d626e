// SPDX-License-Identifier: Apache-2.0
// The mesh model: what the core produces per stereo frame and what the box streams. The topology
// (grid coordinates and quad faces) is fixed by the rest pose; each frame carries positions and
// states only.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

namespace skincap::core {

// Per-vertex state (paper sections 6 to 6.5). The values are on the wire and in PLY files: keep
// them.
enum class VertexState : uint8_t {
    triangulated = 0,  // seen in two views, passed the validity criterion
    // Measured at reduced precision: re-estimated from one view and its neighbours' distances
    // (section 6.3), or triangulated in both views where its predicted error is above state 0's
    // bound (TrackerParams::state0_max_error_mm: grazing angles, a noisy take).
    one_view = 1,
    interpolated = 2,  // hidden in both views, filled from its neighbours (section 6.4)
    lost = 3,          // no estimate; position is the last known one
};
constexpr int kVertexStateCount = 4;

struct MeshTopology {
    std::vector<cv::Point2i> grid_uv;                // integer grid coordinates, one per vertex
    std::vector<std::array<int32_t, 4>> neighbours;  // 4-neighbours (+u, +v, -u, -v), -1 where none
    std::vector<std::array<uint32_t, 4>> quads;      // faces, counter-clockwise in (u,v)
    // A fabric closed on itself (a sleeve's seam): where period.x > 0, (u, v) and (u + period.x, v)
    // are the same corner, so the grid's neighbours and faces continue across the seam; the same
    // for period.y and v. 0: open along that axis. A period is 0 or at least kMinGridPeriod.
    cv::Point2i period{0, 0};

    size_t vertex_count() const { return grid_uv.size(); }

    // Builds neighbours and quads from grid coordinates (a quad wherever all four corners exist),
    // across the seam where the grid is periodic. A period below kMinGridPeriod counts as 0.
    static MeshTopology from_grid(std::vector<cv::Point2i> grid_uv, cv::Point2i period = {0, 0});
    // The grid coordinate u (axis 0) or v (axis 1) on the seam's periodic axis brought into
    // [0, period) (unchanged where that axis is open): two corners are the same where their
    // wrapped coordinates are.
    cv::Point2i wrapped(cv::Point2i uv) const { return wrapped(uv, period); }
    // The same for a period without a topology (readers checking for repeated corners).
    static cv::Point2i wrapped(cv::Point2i uv, cv::Point2i period);
};
constexpr int kMinGridPeriod = 3;  // a closed grid of fewer squares around has no quads of its own
// A period a reader accepts: 0 (open) or kMinGridPeriod..max (max: what its coordinates allow).
constexpr bool grid_period_ok(int64_t p, int64_t max) {
    return p == 0 || (p >= kMinGridPeriod && p <= max);
}

struct FrameReport {
    std::array<uint32_t, kVertexStateCount> state_counts{};
    double edge_mean_mm = 0;   // mean 4-neighbour edge length of this frame's state-0 vertices [mm]
    double edge_sigma_mm = 0;  // its standard deviation [mm]
    int32_t newton_iterations = 0;  // the most any one-view estimate (paper 6.3) took this frame
};

struct MeshFrame {
    uint64_t frame_index = 0;
    int64_t capture_ns = 0;  // mid-exposure [ns, box clock]
    std::shared_ptr<const MeshTopology> topology;
    std::vector<cv::Point3f> pos_mm;  // left-camera frame [mm], one per topology vertex
    std::vector<VertexState> state;
    FrameReport report;

    // Counts states and edge statistics from pos_mm/state into report.
    void update_report();
};

}  // namespace skincap::core
