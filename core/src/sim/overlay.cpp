// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/sim/overlay.hpp"

#include <algorithm>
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

namespace {

constexpr int kShift = 4;  // sub-pixel drawing: positions in 1/16 px
cv::Point fix(cv::Point2f p) {
    return {cvRound(p.x * 16), cvRound(p.y * 16)};
}
int fix(double r) {
    return std::max(1, cvRound(r * 16));
}

bool flag(const std::vector<uint8_t>& v, size_t i) {
    return i < v.size() && v[i] != 0;
}

// The marks, shared by the corners and the legend.
void dot(cv::Mat& bgr, cv::Point2f p, double r, const cv::Scalar& c, bool found) {
    if (found)
        cv::circle(bgr, fix(p), fix(r), c, cv::FILLED, cv::LINE_AA, kShift);
    else
        cv::circle(bgr, fix(p), fix(r * 5 / 3), c, std::max(1, cvRound(r / 3)), cv::LINE_AA,
                   kShift);
}
void joined_mark(cv::Mat& bgr, cv::Point2f p, double r) {
    const int t = std::max(2, cvRound(r * 2 / 3));
    cv::circle(bgr, fix(p), fix(r * 2.6 + t / 2.0 + 1), kBackColour, 1, cv::LINE_AA, kShift);
    cv::circle(bgr, fix(p), fix(r * 2.6), kJoinedColour, t, cv::LINE_AA, kShift);
}
void back_mark(cv::Mat& bgr, cv::Point2f p, double r) {
    const int t = std::max(1, cvRound(r / 3));
    cv::circle(bgr, fix(p), fix(r + 1 + t / 2.0), kBackColour, t, cv::LINE_AA, kShift);
}

cv::Rect draw_legend(cv::Mat& bgr, const OverlayCounts& n, const OverlayOptions& o) {
    const int font = cv::FONT_HERSHEY_SIMPLEX;
    const double scale = cv::getFontScaleFromHeight(font, std::max(6, o.legend_text_px), 1);
    const int thick = std::max(1, o.legend_text_px / 12);
    std::vector<std::string> rows = {
        "state 0 (two views): " + std::to_string(n.state[0]),
        "state 1 (less precise): " + std::to_string(n.state[1]),
        "state 2 (interpolated): " + std::to_string(n.state[2]),
        "state 3 (lost): " + std::to_string(n.state[3]),
        "joined this frame: " + std::to_string(n.joined),
        "back to state 0: " + std::to_string(n.back_to_0),
    };
    const int marks = int(rows.size());
    if (!o.title.empty())
        rows.insert(rows.begin(), o.title);
    const int line = o.legend_text_px * 17 / 10, pad = o.legend_text_px / 2 + 2;
    const int mark_w = std::max(o.legend_text_px, int(o.dot_px * 6.5));
    int text_w = 0;
    for (size_t r = 0; r < rows.size(); ++r) {
        int base = 0;
        const int w = cv::getTextSize(rows[r], font, scale, thick, &base).width;
        text_w = std::max(text_w, int(r) < int(rows.size()) - marks ? w - pad - mark_w : w);
    }
    cv::Rect box(pad, pad, pad * 3 + mark_w + text_w, pad * 2 + line * int(rows.size()));
    box &= cv::Rect(0, 0, bgr.cols, bgr.rows);
    if (box.empty())
        return {};
    cv::Mat roi = bgr(box);
    roi.convertTo(roi, -1, 0.25);  // darkened, the image still faintly behind
    cv::rectangle(bgr, box, {200, 200, 200}, 1, cv::LINE_8);
    for (size_t r = 0; r < rows.size(); ++r) {
        const int y = box.y + pad + line * int(r) + line / 2;
        const cv::Point2f m(float(box.x + pad + mark_w / 2.0), float(y));
        const int k = int(r) - (int(rows.size()) - marks);  // the mark's row, -1: the title
        if (k < 0) {
            cv::putText(bgr, rows[r], cv::Point(box.x + pad, y + o.legend_text_px / 2), font, scale,
                        {255, 255, 255}, thick, cv::LINE_AA);
            continue;
        }
        if (k < 4) {
            dot(bgr, m, o.dot_px, state_colour(VertexState(k)), true);
        } else {
            dot(bgr, m, o.dot_px, state_colour(VertexState::triangulated), true);
            if (k == 4)
                joined_mark(bgr, m, o.dot_px);
            else
                back_mark(bgr, m, o.dot_px);
        }
        cv::putText(bgr, rows[r], cv::Point(box.x + pad * 2 + mark_w, y + o.legend_text_px / 2),
                    font, scale, {255, 255, 255}, thick, cv::LINE_AA);
    }
    return box;
}

}  // namespace

cv::Rect draw_overlay(const cv::Mat& gray8, const MeshTopology& topo,
                      const std::vector<cv::Point2f>& px, const std::vector<uint8_t>& found,
                      const std::vector<VertexState>& state, const OverlayOptions& o, cv::Mat& bgr,
                      OverlayCounts* counts) {
    cv::cvtColor(gray8, bgr, cv::COLOR_GRAY2BGR);
    const size_t n = std::min({topo.vertex_count(), px.size(), found.size(), state.size()});
    OverlayCounts c;
    for (size_t i = 0; i < state.size(); ++i) {
        if (size_t(state[i]) < c.state.size())
            ++c.state[size_t(state[i])];
        c.joined += flag(o.joined, i);
        c.back_to_0 += flag(o.back_to_0, i);
    }
    for (size_t i = 0; i < n; ++i) {
        for (int k = 0; k < 2; ++k) {  // +u and +v: each edge once
            const int32_t j = topo.neighbours[i][size_t(k)];
            if (j < 0 || size_t(j) >= n || !found[i] || !found[size_t(j)])
                continue;
            cv::line(bgr, fix(px[i]), fix(px[size_t(j)]), {200, 120, 40}, 1, cv::LINE_AA, kShift);
        }
    }
    // The growth marks first, under the dots: a neighbour's dot stays whole.
    for (size_t i = 0; i < n; ++i) {
        if (flag(o.joined, i))
            joined_mark(bgr, px[i], o.dot_px);
        else if (flag(o.back_to_0, i))
            back_mark(bgr, px[i], o.dot_px);
    }
    for (size_t i = 0; i < n; ++i) {
        dot(bgr, px[i], o.dot_px, state_colour(state[i]), found[i] != 0);
        if (o.labels) {
            const std::string t =
                std::to_string(topo.grid_uv[i].x) + "," + std::to_string(topo.grid_uv[i].y);
            cv::putText(bgr, t, cv::Point(int(px[i].x) + 4, int(px[i].y) - 4),
                        cv::FONT_HERSHEY_PLAIN, 0.8, {0, 255, 255}, 1, cv::LINE_AA);
        }
    }
    if (counts)
        *counts = c;
    return o.legend ? draw_legend(bgr, c, o) : cv::Rect();
}

void overlay_growth(const std::vector<VertexState>& previous, const std::vector<VertexState>& now,
                    bool first, OverlayOptions& o) {
    o.joined.assign(now.size(), 0);
    o.back_to_0.assign(now.size(), 0);
    if (first)
        return;
    for (size_t i = 0; i < now.size(); ++i) {
        if (i >= previous.size())
            o.joined[i] = 1;
        else if (previous[i] != VertexState::triangulated && now[i] == VertexState::triangulated)
            o.back_to_0[i] = 1;
    }
}

}  // namespace skincap::core
