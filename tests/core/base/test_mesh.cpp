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
// With a period, coordinates that differ by a multiple of it are the same corner.
MeshTopology brute_force(const std::vector<cv::Point2i>& g, cv::Point2i period = {0, 0}) {
    MeshTopology t;
    t.grid_uv = g;
    auto same = [](int a, int b, int p) { return p > 0 ? ((int64_t(a) - b) % p) == 0 : a == b; };
    auto find = [&](int u, int v) {
        int32_t r = -1;
        for (size_t i = 0; i < g.size(); ++i)
            if (same(g[i].x, u, period.x) && same(g[i].y, v, period.y))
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

// A sleeve closed on itself: 12 squares around (u), 5 rows along it. The grid's u runs past the
// seam (from -3, as a lattice that started anywhere does): neighbours and quads continue across
// it, exactly one ring of quads per row gap, and the same with v as the periodic axis.
TEST(MeshTopology, FromGridWrapsAcrossTheSeam) {
    std::mt19937 rng(11);
    std::vector<cv::Point2i> ring;
    for (int v = 0; v < 5; ++v)
        for (int u = -3; u < 9; ++u)
            ring.emplace_back(u, v);
    std::shuffle(ring.begin(), ring.end(), rng);
    const MeshTopology t = MeshTopology::from_grid(ring, {12, 0});
    EXPECT_EQ(t.period, cv::Point2i(12, 0));
    expect_same(t, brute_force(ring, {12, 0}));
    EXPECT_EQ(t.quads.size(), 12u * 4u);  // open, it would be 11 x 4
    EXPECT_EQ(MeshTopology::from_grid(ring).quads.size(), 11u * 4u);
    for (size_t i = 0; i < t.vertex_count(); ++i)
        for (int k = 0; k < 4; ++k)
            EXPECT_GE(t.neighbours[i][size_t(k)], k % 2 == 0 ? 0 : -1) << "vertex " << i;
    EXPECT_EQ(t.wrapped({-3, 2}), cv::Point2i(9, 2));
    EXPECT_EQ(t.wrapped({25, -7}), cv::Point2i(1, -7));

    std::vector<cv::Point2i> swapped;
    for (const cv::Point2i& p : ring)
        swapped.emplace_back(p.y, p.x + 40);  // v around, from 37 past the seam at 48
    expect_same(MeshTopology::from_grid(swapped, {0, 12}), brute_force(swapped, {0, 12}));
    // A partial ring (a lattice that has not gone all the way round) has no quads across it; a
    // period below 3 counts as open.
    std::vector<cv::Point2i> part;
    for (const cv::Point2i& p : ring)
        if (p.x < 6)
            part.push_back(p);
    expect_same(MeshTopology::from_grid(part, {12, 0}), brute_force(part, {12, 0}));
    EXPECT_EQ(MeshTopology::from_grid(part, {12, 0}).quads.size(),
              MeshTopology::from_grid(part).quads.size());
    EXPECT_EQ(MeshTopology::from_grid(ring, {2, 0}).period, cv::Point2i(0, 0));
}

}  // namespace
}  // namespace skincap::core
