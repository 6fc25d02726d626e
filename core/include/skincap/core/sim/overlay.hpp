// SPDX-License-Identifier: Apache-2.0
// Pictures for people: a view's image with the tracked corners coloured by state and the lattice
// edges, as in the paper's figures 1, 2, 5 and 6, and the lattice's growth: the corners that joined
// it in this frame and those that came back to state 0.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/mesh.hpp"

namespace skincap::core {

// BGR colour of a vertex state: 0 green, 1 yellow, 2 cyan, 3 red.
cv::Scalar state_colour(VertexState s);

// The growth marks' BGR colours: a corner that joined the lattice in this frame gets a magenta ring
// (255, 0, 255) with a thin white outline outside it; a corner back in state 0 after another state
// in the previous frame gets a small white ring (255, 255, 255) just around its dot.
inline const cv::Scalar kJoinedColour{255, 0, 255};
inline const cv::Scalar kBackColour{255, 255, 255};

struct OverlayOptions {
    // Per vertex (by topology index; shorter or empty: none): 1 where the vertex joined the lattice
    // in this frame, 1 where it came back to state 0 this frame from another state.
    std::vector<uint8_t> joined, back_to_0;
    bool labels = false;  // each corner's (u,v), so that a user can name corners in a rig file
    bool legend = true;   // a box in the top-left corner: state colours, the marks, counts
    std::string title;    // the legend's first row when not empty (e.g. "frame 12, left")
    // Dot radius [px] of a corner found in this view (the not-found ring and the marks scale with
    // it), and the legend's text height [px].
    double dot_px = 3;
    int legend_text_px = 14;
};

// The legend's counts: vertices per state, joined this frame, back to state 0 this frame.
struct OverlayCounts {
    std::array<uint32_t, kVertexStateCount> state{};
    uint32_t joined = 0, back_to_0 = 0;
};

// Draws onto a BGR copy of gray8: lattice edges between corners found in this view, each corner as
// a dot in its state's colour (a ring where the corner was not found in this view), the growth
// marks, the (u,v) labels and the legend, as the options ask. Returns the legend's box (empty
// without a legend) and, with counts, the counts it shows (over all vertices, found or not).
cv::Rect draw_overlay(const cv::Mat& gray8, const MeshTopology& topo,
                      const std::vector<cv::Point2f>& px, const std::vector<uint8_t>& found,
                      const std::vector<VertexState>& state, const OverlayOptions& options,
                      cv::Mat& bgr, OverlayCounts* counts = nullptr);

// The growth between two frames' states (the tracker appends the vertices that join the lattice at
// the end of its topology): joined[i] = 1 for i >= previous.size(); back_to_0[i] = 1 where
// previous[i] was not state 0 and now[i] is. Frame 0 (no previous frame): pass an empty previous
// and first = true: nothing joined, nothing came back.
void overlay_growth(const std::vector<VertexState>& previous, const std::vector<VertexState>& now,
                    bool first, OverlayOptions& options);

}  // namespace skincap::core
