// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/base/mesh.hpp"

#include <cmath>
#include <map>
#include <utility>

namespace skincap::core {

MeshTopology MeshTopology::from_grid(std::vector<cv::Point2i> grid_uv) {
    MeshTopology t;
    t.grid_uv = std::move(grid_uv);
    std::map<std::pair<int, int>, int32_t> index;
    for (size_t i = 0; i < t.grid_uv.size(); ++i) {
        index[{t.grid_uv[i].x, t.grid_uv[i].y}] = static_cast<int32_t>(i);
    }
    auto find = [&](int u, int v) -> int32_t {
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
