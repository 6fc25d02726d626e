// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/anim/subdivision.hpp"

#include <map>
#include <utility>

namespace skincap::core {

namespace {

QuadMesh step(const QuadMesh& m) {
    const size_t nv = m.pos.size(), nf = m.quads.size();
    // Edges by their (low, high) vertex pair, numbered in order of first appearance.
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> edge_id;
    std::vector<std::pair<uint32_t, uint32_t>> edges;
    std::vector<std::array<int64_t, 2>> edge_faces;  // up to two faces per edge (-1: none)
    std::vector<std::array<uint32_t, 4>> face_edges(nf);
    std::vector<uint32_t> edge_face_count;
    for (size_t f = 0; f < nf; ++f) {
        for (size_t i = 0; i < 4; ++i) {
            const uint32_t a = m.quads[f][i], b = m.quads[f][(i + 1) % 4];
            const auto key = std::minmax(a, b);
            auto [it, added] = edge_id.try_emplace({key.first, key.second}, uint32_t(edges.size()));
            if (added) {
                edges.emplace_back(key.first, key.second);
                edge_faces.push_back({-1, -1});
                edge_face_count.push_back(0);
            }
            const uint32_t e = it->second;
            if (edge_face_count[e] < 2)
                edge_faces[e][edge_face_count[e]] = int64_t(f);
            ++edge_face_count[e];
            face_edges[f][i] = e;
        }
    }
    const size_t ne = edges.size();
    std::vector<cv::Point3d> face_pt(nf);
    std::vector<cv::Point2d> face_uv(nf);
    const bool has_uv = m.uv.size() == nv;
    for (size_t f = 0; f < nf; ++f) {
        for (uint32_t v : m.quads[f]) {
            face_pt[f] += m.pos[v] * 0.25;
            if (has_uv)
                face_uv[f] += m.uv[v] * 0.25;
        }
    }
    // Edge points: interior edges average their ends and the two face points; boundary (and
    // non-manifold) edges stay on the boundary curve, at their midpoint.
    std::vector<cv::Point3d> edge_pt(ne);
    for (size_t e = 0; e < ne; ++e) {
        const cv::Point3d mid = (m.pos[edges[e].first] + m.pos[edges[e].second]) * 0.5;
        if (edge_face_count[e] == 2) {
            const cv::Point3d fm =
                (face_pt[size_t(edge_faces[e][0])] + face_pt[size_t(edge_faces[e][1])]) * 0.5;
            edge_pt[e] = (mid + fm) * 0.5;
        } else {
            edge_pt[e] = mid;
        }
    }
    // Vertex points.
    std::vector<cv::Point3d> face_sum(nv), mid_sum(nv), bnd_sum(nv);
    std::vector<int> faces_at(nv, 0), edges_at(nv, 0), bnd_at(nv, 0);
    for (size_t f = 0; f < nf; ++f) {
        for (uint32_t v : m.quads[f]) {
            face_sum[v] += face_pt[f];
            ++faces_at[v];
        }
    }
    for (size_t e = 0; e < ne; ++e) {
        const auto [a, b] = edges[e];
        const cv::Point3d mid = (m.pos[a] + m.pos[b]) * 0.5;
        for (uint32_t v : {a, b}) {
            mid_sum[v] += mid;
            ++edges_at[v];
        }
        if (edge_face_count[e] != 2) {
            bnd_sum[a] += m.pos[b];
            bnd_sum[b] += m.pos[a];
            ++bnd_at[a];
            ++bnd_at[b];
        }
    }
    QuadMesh out;
    out.pos.resize(nv + ne + nf);
    for (size_t v = 0; v < nv; ++v) {
        const cv::Point3d& p = m.pos[v];
        if (faces_at[v] == 0) {
            out.pos[v] = p;  // in no quad: not part of the surface
        } else if (bnd_at[v] == 0) {
            const double n = edges_at[v];
            const cv::Point3d q = face_sum[v] * (1.0 / faces_at[v]);
            const cv::Point3d r = mid_sum[v] * (1.0 / n);
            out.pos[v] = (q + 2.0 * r + (n - 3.0) * p) * (1.0 / n);
        } else if (bnd_at[v] == 2 && faces_at[v] > 1) {
            out.pos[v] = (bnd_sum[v] + 6.0 * p) * 0.125;
        } else {
            out.pos[v] = p;  // a corner (one face) or a non-manifold vertex: kept sharp
        }
    }
    for (size_t e = 0; e < ne; ++e)
        out.pos[nv + e] = edge_pt[e];
    for (size_t f = 0; f < nf; ++f)
        out.pos[nv + ne + f] = face_pt[f];
    if (has_uv) {
        out.uv.resize(out.pos.size());
        for (size_t v = 0; v < nv; ++v)
            out.uv[v] = m.uv[v];
        for (size_t e = 0; e < ne; ++e)
            out.uv[nv + e] = (m.uv[edges[e].first] + m.uv[edges[e].second]) * 0.5;
        for (size_t f = 0; f < nf; ++f)
            out.uv[nv + ne + f] = face_uv[f];
    }
    out.quads.reserve(nf * 4);
    for (size_t f = 0; f < nf; ++f) {
        const uint32_t fc = uint32_t(nv + ne + f);
        for (size_t i = 0; i < 4; ++i) {
            const uint32_t e_next = uint32_t(nv + face_edges[f][i]);
            const uint32_t e_prev = uint32_t(nv + face_edges[f][(i + 3) % 4]);
            out.quads.push_back({m.quads[f][i], e_next, fc, e_prev});
        }
    }
    return out;
}

}  // namespace

QuadMesh catmull_clark(const QuadMesh& mesh, int levels) {
    QuadMesh m = mesh;
    for (int l = 0; l < levels; ++l)
        m = step(m);
    return m;
}

}  // namespace skincap::core
