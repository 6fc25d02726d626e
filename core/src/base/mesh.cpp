// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/base/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <utility>
#include <vector>

namespace skincap::core {

namespace {

int wrap_axis(int x, int period) {
    if (period <= 0)
        return x;
    const int r = int(int64_t(x) % period);
    return r < 0 ? r + period : r;
}

}  // namespace

cv::Point2i MeshTopology::wrapped(cv::Point2i uv, cv::Point2i period) {
    return {wrap_axis(uv.x, period.x), wrap_axis(uv.y, period.y)};
}

MeshTopology MeshTopology::from_grid(std::vector<cv::Point2i> grid_uv, cv::Point2i period) {
    MeshTopology t;
    t.grid_uv = std::move(grid_uv);
    t.period = {period.x >= kMinGridPeriod ? period.x : 0,
                period.y >= kMinGridPeriod ? period.y : 0};
    // (u, v) -> vertex: a dense table over the grid's bounding box where that is small (a lattice
    // is compact; the tracker rebuilds it whenever corners join), else an ordered map. The last
    // vertex of a repeated (u, v) wins in both. Periodic axes are looked up wrapped.
    const cv::Point2i first = t.grid_uv.empty() ? cv::Point2i() : t.wrapped(t.grid_uv[0]);
    int u0 = first.x, u1 = first.x, v0 = first.y, v1 = first.y;
    for (const cv::Point2i& g0 : t.grid_uv) {
        const cv::Point2i g = t.wrapped(g0);
        u0 = std::min(u0, g.x), u1 = std::max(u1, g.x);
        v0 = std::min(v0, g.y), v1 = std::max(v1, g.y);
    }
    const int64_t cols = int64_t(u1) - u0 + 1, rows = int64_t(v1) - v0 + 1;
    const int64_t cells = 8 * int64_t(t.grid_uv.size()) + 4096;  // (each side first: no overflow)
    const bool dense = !t.grid_uv.empty() && cols <= cells && rows <= cells && cols * rows <= cells;
    std::vector<int32_t> table;
    std::map<std::pair<int, int>, int32_t> index;
    if (dense) {
        table.assign(size_t(cols * rows), -1);
        for (size_t i = 0; i < t.grid_uv.size(); ++i) {
            const cv::Point2i g = t.wrapped(t.grid_uv[i]);
            table[size_t((int64_t(g.y) - v0) * cols + (int64_t(g.x) - u0))] =
                static_cast<int32_t>(i);
        }
    } else {
        for (size_t i = 0; i < t.grid_uv.size(); ++i) {
            const cv::Point2i g = t.wrapped(t.grid_uv[i]);
            index[{g.x, g.y}] = static_cast<int32_t>(i);
        }
    }
    auto find = [&](int u0_, int v0_) -> int32_t {
        const cv::Point2i w = t.wrapped({u0_, v0_});
        const int u = w.x, v = w.y;
        if (dense) {
            const int64_t du = int64_t(u) - u0, dv = int64_t(v) - v0;
            if (du < 0 || du >= cols || dv < 0 || dv >= rows)
                return -1;
            return table[size_t(dv * cols + du)];
        }
        auto it = index.find({u, v});
        return it == index.end() ? -1 : it->second;
    };
    t.neighbours.resize(t.grid_uv.size());
    for (size_t i = 0; i < t.grid_uv.size(); ++i) {
        const int u = t.grid_uv[i].x, v = t.grid_uv[i].y;
        t.neighbours[i] = {find(u + 1, v), find(u, v + 1), find(u - 1, v), find(u, v - 1)};
        const int32_t a = static_cast<int32_t>(i), b = find(u + 1, v), c = find(u + 1, v + 1),
                      d = find(u, v + 1);
        if (b >= 0 && c >= 0 && d >= 0) {
            t.quads.push_back({static_cast<uint32_t>(a), static_cast<uint32_t>(b),
                               static_cast<uint32_t>(c), static_cast<uint32_t>(d)});
        }
    }
    return t;
}

void MeshFrame::update_report() {
    report = FrameReport{};
    for (VertexState s : state)
        ++report.state_counts[static_cast<size_t>(s)];
    if (!topology)
        return;
    // Each undirected edge once (+u and +v), between two state-0 vertices.
    double sum = 0, sum2 = 0;
    size_t n = 0;
    for (size_t i = 0; i < topology->vertex_count(); ++i) {
        if (state[i] != VertexState::triangulated)
            continue;
        for (int k = 0; k < 2; ++k) {
            const int32_t j = topology->neighbours[i][k];
            if (j < 0 || state[j] != VertexState::triangulated)
                continue;
            const cv::Point3f d = pos_mm[i] - pos_mm[j];
            const double len = std::sqrt(double(d.x) * d.x + double(d.y) * d.y + double(d.z) * d.z);
            sum += len;
            sum2 += len * len;
            ++n;
        }
    }
    if (n > 0) {
        report.edge_mean_mm = sum / double(n);
        report.edge_sigma_mm =
            std::sqrt(std::max(0.0, sum2 / double(n) - report.edge_mean_mm * report.edge_mean_mm));
    }
}

}  // namespace skincap::core
