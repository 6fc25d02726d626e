// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/anim/joints.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace skincap::core {

namespace {

int32_t find_uv(const MeshTopology& topo, cv::Point2i uv) {
    for (size_t i = 0; i < topo.grid_uv.size(); ++i)
        if (topo.grid_uv[i] == uv)
            return int32_t(i);
    return -1;
}

cv::Vec3d normalized(const cv::Vec3d& v) {
    const double n = cv::norm(v);
    return n > 0 ? v / n : v;
}

}  // namespace

Result<std::vector<JointCorners>> resolve_joints(const Rig& rig, const MeshTopology& topo,
                                                 const std::vector<cv::Point2f>& rest_left_px,
                                                 const std::string& rig_file) {
    std::vector<JointCorners> out;
    for (const RigJoint& j : rig.joints) {
        const std::string at = rig_file + ": joint '" + j.name + "'";
        JointCorners jc;
        jc.name = j.name;
        jc.parent = j.parent_index;
        int32_t v = -1;
        if (j.by_pixel) {
            if (rest_left_px.size() != topo.vertex_count())
                return make_error(Errc::not_found,
                                  at + ": names a pixel, but the rest pose's left-image "
                                       "positions are not available (rest_model.yml)");
            double best = std::numeric_limits<double>::infinity();
            for (size_t i = 0; i < rest_left_px.size(); ++i) {
                const double dx = double(rest_left_px[i].x) - j.pixel_px.x;
                const double dy = double(rest_left_px[i].y) - j.pixel_px.y;
                const double d = dx * dx + dy * dy;
                if (d < best) {  // ties: the lower index, so the choice is deterministic
                    best = d;
                    v = int32_t(i);
                }
            }
            if (v < 0)
                return make_error(Errc::not_found, at + ": the rest pose has no corners");
        } else {
            v = find_uv(topo, j.uv);
            if (v < 0)
                return make_error(Errc::not_found, at + ": corner (" + std::to_string(j.uv.x) +
                                                       "," + std::to_string(j.uv.y) +
                                                       ") is not in the rest pose's lattice");
        }
        jc.vertex = uint32_t(v);
        jc.uv = topo.grid_uv[size_t(v)];
        const auto& nb = topo.neighbours[size_t(v)];  // +u, +v, -u, -v
        if (nb[0] < 0 && nb[2] < 0)
            return make_error(Errc::invalid_argument,
                              at + ": corner (" + std::to_string(jc.uv.x) + "," +
                                  std::to_string(jc.uv.y) +
                                  ") has no neighbour along u to orient the joint");
        if (nb[1] < 0 && nb[3] < 0)
            return make_error(Errc::invalid_argument,
                              at + ": corner (" + std::to_string(jc.uv.x) + "," +
                                  std::to_string(jc.uv.y) +
                                  ") has no neighbour along v to orient the joint");
        jc.u_plus = nb[0] >= 0 ? uint32_t(nb[0]) : jc.vertex;
        jc.v_plus = nb[1] >= 0 ? uint32_t(nb[1]) : jc.vertex;
        jc.u_minus = nb[2] >= 0 ? uint32_t(nb[2]) : jc.vertex;
        jc.v_minus = nb[3] >= 0 ? uint32_t(nb[3]) : jc.vertex;
        out.push_back(jc);
    }
    return out;
}

std::vector<JointPose> compute_joints(const std::vector<JointCorners>& joints,
                                      const std::vector<cv::Point3f>& pos_mm,
                                      const std::vector<VertexState>& state) {
    std::vector<JointPose> out(joints.size());
    auto p = [&](uint32_t i) {
        const cv::Point3f& q = pos_mm[i];
        return cv::Vec3d(q.x, q.y, q.z);
    };
    for (size_t k = 0; k < joints.size(); ++k) {
        const JointCorners& j = joints[k];
        JointPose& o = out[k];
        const cv::Vec3d c = p(j.vertex);
        o.pos_mm = {c[0], c[1], c[2]};
        // Central differences where both neighbours exist: the tangent at the corner itself, not
        // half an edge away.
        const cv::Vec3d tu = p(j.u_plus) - p(j.u_minus);
        const cv::Vec3d tv = p(j.v_plus) - p(j.v_minus);
        const cv::Vec3d x = normalized(tu);
        const cv::Vec3d z = normalized(tu.cross(tv));
        const cv::Vec3d y = z.cross(x);
        // A collapsed neighbourhood (coincident corners) has no frame: identity rather than a
        // singular matrix that would turn into NaN angles downstream.
        if (cv::norm(tu.cross(tv)) > 0)
            o.frame = cv::Matx33d(x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]);
        uint8_t worst = 0;
        for (uint32_t i : {j.vertex, j.u_plus, j.u_minus, j.v_plus, j.v_minus})
            worst = std::max(worst, uint8_t(state[i]));
        o.state = VertexState(worst);
    }
    return out;
}

}  // namespace skincap::core
