// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/base/mesh.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

namespace skincap::core {
namespace {

// What from_grid must build, by brute force: the neighbour at (u + du, v + dv) is the last vertex
// there, and a quad wherever all four corners exist, in vertex order.
MeshTopology brute_force(const std::vector<cv::Point2i>& g) {
    MeshTopology t;
    t.grid_uv = g;
    auto find = [&](int u, int v) {
        int32_t r = -1;
        for (size_t i = 0; i < g.size(); ++i)
            if (g[i].x == u && g[i].y == v)
                r = int32_t(i);
        return r;
    };
    for (const cv::Point2i& p : g) {
        t.neighbours.push_back(
            {find(p.x + 1, p.y), find(p.x, p.y + 1), find(p.x - 1, p.y), find(p.x, p.y - 1)});
        const int32_t b = find(p.x + 1, p.y), c = find(p.x + 1, p.y + 1), d = find(p.x, p.y + 1);
        if (b >= 0 && c >= 0 && d >= 0)
            t.quads.push_back({uint32_t(&p - g.data()), uint32_t(b), uint32_t(c), uint32_t(d)});
    }
    return t;
}

void expect_same(const MeshTopology& got, const MeshTopology& want) {
    ASSERT_EQ(got.neighbours.size(), want.neighbours.size());
    for (size_t i = 0; i < want.neighbours.size(); ++i)
        EXPECT_EQ(got.neighbours[i], want.neighbours[i]) << "vertex " << i;
    ASSERT_EQ(got.quads.size(), want.quads.size());
    for (size_t i = 0; i < want.quads.size(); ++i)
        EXPECT_EQ(got.quads[i], want.quads[i]) << "quad " << i;
}

// A compact lattice with holes and negative (u, v) (the dense table), and a sparse one spread over
// a huge range (the ordered map): both give what the brute force gives.
TEST(MeshTopology, FromGridCompactAndSparseAgreeWithBruteForce) {
    std::mt19937 rng(7);
    std::vector<cv::Point2i> compact;
    for (int v = -6; v <= 9; ++v)
        for (int u = -11; u <= 4; ++u)
            if (rng() % 5 != 0)
                compact.emplace_back(u, v);
    std::shuffle(compact.begin(), compact.end(), rng);
    compact.push_back(compact[3]);  // a repeated (u, v): the last one wins
    expect_same(MeshTopology::from_grid(compact), brute_force(compact));

    std::vector<cv::Point2i> sparse = {{0, 0},
                                       {1, 0},
                                       {1, 1},
                                       {0, 1},
                                       {2000000000, 5},
                                       {-2000000000, -7},
                                       {-1999999999, -7},
                                       {5, -2000000000},
                                       {5, 2000000000}};
    expect_same(MeshTopology::from_grid(sparse), brute_force(sparse));
    EXPECT_EQ(MeshTopology::from_grid({}).vertex_count(), 0u);
}

}  // namespace
}  // namespace skincap::core
