// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/sim/overlay.hpp"

#include <string>

#include <opencv2/imgproc.hpp>

namespace skincap::core {

cv::Scalar state_colour(VertexState s) {
    switch (s) {
        case VertexState::triangulated:
            return {60, 220, 60};
        case VertexState::one_view:
            return {0, 220, 255};
        case VertexState::interpolated:
            return {255, 200, 0};
        case VertexState::lost:
            return {40, 40, 255};
    }
    return {255, 255, 255};
}

void draw_overlay(const cv::Mat& gray8, const MeshTopology& topo,
                  const std::vector<cv::Point2f>& px, const std::vector<uint8_t>& found,
                  const std::vector<VertexState>& state, bool labels, cv::Mat& bgr) {
    cv::cvtColor(gray8, bgr, cv::COLOR_GRAY2BGR);
    const size_t n = std::min({topo.vertex_count(), px.size(), found.size(), state.size()});
    constexpr int kShift = 4;  // sub-pixel drawing: positions in 1/16 px
    auto fix = [](cv::Point2f p) { return cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)); };
    for (size_t i = 0; i < n; ++i) {
        for (int k = 0; k < 2; ++k) {  // +u and +v: each edge once
            const int32_t j = topo.neighbours[i][size_t(k)];
            if (j < 0 || size_t(j) >= n || !found[i] || !found[size_t(j)])
                continue;
            cv::line(bgr, fix(px[i]), fix(px[size_t(j)]), {200, 120, 40}, 1, cv::LINE_AA, kShift);
        }
    }
    for (size_t i = 0; i < n; ++i) {
        const cv::Scalar c = state_colour(state[i]);
        if (found[i])
            cv::circle(bgr, fix(px[i]), 3 << kShift, c, cv::FILLED, cv::LINE_AA, kShift);
        else
            cv::circle(bgr, fix(px[i]), 5 << kShift, c, 1, cv::LINE_AA, kShift);
        if (labels) {
            const std::string t =
                std::to_string(topo.grid_uv[i].x) + "," + std::to_string(topo.grid_uv[i].y);
            cv::putText(bgr, t, cv::Point(int(px[i].x) + 4, int(px[i].y) - 4),
                        cv::FONT_HERSHEY_PLAIN, 0.8, {0, 255, 255}, 1, cv::LINE_AA);
        }
    }
}

}  // namespace skincap::core
