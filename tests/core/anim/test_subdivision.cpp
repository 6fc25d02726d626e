// SPDX-License-Identifier: Apache-2.0
// Catmull-Clark of the quad cage (core/subdivision.hpp): a closed cube against the hand-computed
// first step, a flat grid that must stay flat with its interior vertices in place, and the boundary
// rules of an open surface.
#include <gtest/gtest.h>

#include <cmath>

#include "skincap/core/anim/subdivision.hpp"

namespace {

using skincap::core::catmull_clark;
using skincap::core::QuadMesh;

QuadMesh cube() {
    QuadMesh m;
    for (int i = 0; i < 8; ++i)
        m.pos.emplace_back(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
    // Outward faces, counter-clockwise seen from outside.
    m.quads = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    return m;
}

QuadMesh grid(int n) {  // n x n vertices in the plane z = 0, spacing 1
    QuadMesh m;
    for (int v = 0; v < n; ++v)
        for (int u = 0; u < n; ++u) {
            m.pos.emplace_back(u, v, 0);
            m.uv.emplace_back(u, v);
        }
    for (int v = 0; v + 1 < n; ++v)
        for (int u = 0; u + 1 < n; ++u) {
            const uint32_t a = uint32_t(v * n + u);
            m.quads.push_back({a, a + 1, a + 1 + uint32_t(n), a + uint32_t(n)});
        }
    return m;
}

void expect_point(const cv::Point3d& p, double x, double y, double z) {
    EXPECT_NEAR(p.x, x, 1e-12);
    EXPECT_NEAR(p.y, y, 1e-12);
    EXPECT_NEAR(p.z, z, 1e-12);
}

TEST(CatmullClark, CubeFirstStepMatchesHandComputation) {
    const QuadMesh s = catmull_clark(cube(), 1);
    ASSERT_EQ(s.pos.size(), 8u + 12u + 6u);
    ASSERT_EQ(s.quads.size(), 24u);
    // A corner of valence 3: (Q + 2R) / 3 with Q = (1/3)(1,1,1), R = (2/3)(1,1,1) -> 5/9 each.
    for (int i = 0; i < 8; ++i) {
        const double sx = i & 1 ? 1 : -1, sy = i & 2 ? 1 : -1, sz = i & 4 ? 1 : -1;
        expect_point(s.pos[size_t(i)], sx * 5 / 9, sy * 5 / 9, sz * 5 / 9);
    }
    // The first edge met is 0-2 (x = -1, z = -1): (v0 + v1 + f0 + f1) / 4 = (-3/4, 0, -3/4).
    expect_point(s.pos[8], -0.75, 0, -0.75);
    // Face points last: the centre of face 0 (z = -1).
    expect_point(s.pos[8 + 12], 0, 0, -1);
    // Every vertex of a convex closed cage moves inside it and stays symmetric.
    for (const cv::Point3d& p : s.pos)
        EXPECT_LE(std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)}), 1.0 + 1e-12);
    // Two levels: 98 vertices (V - E + F = 2 with 96 quads).
    const QuadMesh s2 = catmull_clark(cube(), 2);
    EXPECT_EQ(s2.pos.size(), 98u);
    EXPECT_EQ(s2.quads.size(), 96u);
}

TEST(CatmullClark, FlatGridStaysFlatAndRegularVerticesStay) {
    const QuadMesh m = grid(5);
    const QuadMesh s = catmull_clark(m, 2);
    for (const cv::Point3d& p : s.pos)
        EXPECT_EQ(p.z, 0.0);
    // An interior vertex of a regular grid is its own limit; so is a straight boundary's vertex.
    expect_point(s.pos[12], 2, 2, 0);  // centre
    expect_point(s.pos[2], 2, 0, 0);   // middle of the bottom boundary
    expect_point(s.pos[0], 0, 0, 0);   // corner: kept
    // UVs follow the positions on a flat unit grid.
    ASSERT_EQ(s.uv.size(), s.pos.size());
    for (size_t i = 0; i < s.pos.size(); ++i) {
        EXPECT_NEAR(s.uv[i].x, s.pos[i].x, 1e-12);
        EXPECT_NEAR(s.uv[i].y, s.pos[i].y, 1e-12);
    }
}

TEST(CatmullClark, BoundaryRulesOnABentStrip) {
    // One row of three quads, the middle vertices lifted: boundary vertices use (1/8, 6/8, 1/8),
    // boundary edges their midpoint; quads keep their corner order.
    QuadMesh m;
    for (int v = 0; v < 2; ++v)
        for (int u = 0; u < 4; ++u)
            m.pos.emplace_back(u, v, (u == 1 || u == 2) ? 1.0 : 0.0);
    m.quads = {{0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}};
    const QuadMesh s = catmull_clark(m, 1);
    // Vertex 1 lies on the boundary between 0 and 2: (p0 + 6 p1 + p2) / 8.
    expect_point(s.pos[1], (0 + 6 * 1 + 2) / 8.0, 0, (0 + 6 + 1) / 8.0);
    expect_point(s.pos[0], 0, 0, 0);  // a corner (one face)
    // The first edge (0-1) is a boundary edge: its midpoint.
    expect_point(s.pos[8], 0.5, 0, 0.5);
    EXPECT_EQ(s.quads[0][0], 0u);
    EXPECT_EQ(s.quads[0][2], uint32_t(8 + 10));  // face point of quad 0 (10 edges)
}

TEST(CatmullClark, VerticesInNoQuadAreKept) {
    QuadMesh m = grid(2);
    m.pos.emplace_back(7, 7, 7);
    const QuadMesh s = catmull_clark(m, 1);
    expect_point(s.pos[4], 7, 7, 7);
}

}  // namespace
