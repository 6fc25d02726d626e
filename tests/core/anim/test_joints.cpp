// SPDX-License-Identifier: Apache-2.0
// Rig files and joints (core/rig.hpp, core/joints.hpp): the parser's refusals name the file and
// key; joints resolve by grid coordinates and by pixel; the orientation frame follows a rigid
// motion of the lattice exactly; the state is the worst of the corners used. Also the rig-writing
// aid: frame 0's overlay draws the (u,v) labels.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "skincap/core/anim/joints.hpp"
#include "skincap/core/anim/rig.hpp"
#include "skincap/core/sim/overlay.hpp"

namespace {

using namespace skincap;
using namespace skincap::core;

constexpr const char* kRig = R"(name: arm
joints:
  - name: wrist
    parent: elbow
    uv: [4, 1]
  - name: shoulder
    uv: [0, 1]
  - { name: elbow, parent: shoulder, pixel: [20.5, 10] }
)";

TEST(RigFile, ParsesAndOrdersParentsFirst) {
    auto rig = parse_rig(kRig, "arm.yml");
    ASSERT_TRUE(rig.ok()) << rig.error().message;
    EXPECT_EQ(rig->name, "arm");
    ASSERT_EQ(rig->joints.size(), 3u);
    EXPECT_EQ(rig->joints[0].name, "shoulder");
    EXPECT_EQ(rig->joints[0].parent_index, -1);
    EXPECT_EQ(rig->joints[1].name, "elbow");
    EXPECT_EQ(rig->joints[1].parent_index, 0);
    EXPECT_TRUE(rig->joints[1].by_pixel);
    EXPECT_DOUBLE_EQ(rig->joints[1].pixel_px.x, 20.5);
    EXPECT_EQ(rig->joints[2].name, "wrist");
    EXPECT_EQ(rig->joints[2].parent_index, 1);
    EXPECT_EQ(rig->joints[2].uv, cv::Point2i(4, 1));
}

struct BadRig {
    const char* text;
    const char* expect;  // in the message, after the file name
};

TEST(RigFile, RefusesBadInputNamingFileAndKey) {
    const BadRig cases[] = {
        {"joints:\n  - {name: a, uv: [0, 0]}\ncolour: red\n", "key 'colour' is not a known key"},
        {"joints:\n  - {name: a, uv: [0, 0], weight: 2}\n",
         "key 'joints[0].weight' is not a known"},
        {"name: arm\n", "key 'joints' is missing"},
        {"joints: []\n", "key 'joints' must be a sequence of 1 to"},
        {"joints:\n  - {name: a}\n", "key 'joints.a' needs exactly one of 'uv' and 'pixel'"},
        {"joints:\n  - {name: a, uv: [0, 0], pixel: [1, 2]}\n", "needs exactly one of"},
        {"joints:\n  - {name: a, uv: [0.5, 0]}\n", "key 'joints.a.uv' must be an integer"},
        {"joints:\n  - {name: a, uv: [0, 0, 0]}\n", "key 'joints.a.uv' must be a sequence of 2"},
        {"joints:\n  - {name: a, pixel: [-1, 0]}\n", "key 'joints.a.pixel' must lie in"},
        {"joints:\n  - {name: a, pixel: [.nan, 0]}\n", "key 'joints.a.pixel' must be finite"},
        {"joints:\n  - {name: a b, uv: [0, 0]}\n", "may hold only letters"},
        {"joints:\n  - {name: a, uv: [0, 0]}\n  - {name: a, uv: [1, 0], parent: a}\n",
         "'a' is named twice"},
        {"joints:\n  - {name: a, uv: [0, 0]}\n  - {name: b, uv: [1, 0], parent: c}\n",
         "key 'joints.b.parent' 'c' is not a joint of the rig"},
        {"joints:\n  - {name: a, uv: [0, 0]}\n  - {name: b, uv: [1, 0]}\n", "exactly one root"},
        {"joints:\n  - {name: r, uv: [9, 9]}\n  - {name: a, uv: [0, 0], parent: b}\n"
         "  - {name: b, uv: [1, 0], parent: a}\n",
         "makes a cycle"},
        {"joints: [\n", "malformed YAML"},
    };
    for (const BadRig& c : cases) {
        auto rig = parse_rig(c.text, "bad_rig.yml");
        ASSERT_FALSE(rig.ok()) << c.text;
        EXPECT_EQ(rig.error().message.rfind("bad_rig.yml", 0), 0u) << rig.error().message;
        EXPECT_NE(rig.error().message.find(c.expect), std::string::npos)
            << "expected '" << c.expect << "' in: " << rig.error().message;
    }
}

TEST(TargetSkeletonFile, DefaultsAndRefusals) {
    auto t = parse_target_skeleton(
        "joints:\n  shoulder: [0, 1400, 0]\n  elbow: [0, 1100, 0]\n  wrist: [0, 850, 40]\n"
        "  hand: [0, 800, 40]\n",
        "t.yml");
    ASSERT_TRUE(t.ok()) << t.error().message;
    EXPECT_EQ(t->names.size(), 4u);
    EXPECT_EQ(t->register_names, (std::vector<std::string>{"shoulder", "elbow", "wrist"}));
    EXPECT_EQ(t->scale_from, "elbow");  // paper 7.2: the second and third joints give the scale
    EXPECT_EQ(t->scale_to, "wrist");
    EXPECT_DOUBLE_EQ(t->pos_mm[2].z, 40);
    const BadRig cases[] = {
        {"joints:\n  a: [0, 0, 0]\n  b: [1, 0, 0]\n", "key 'register' needs at least 3 joints"},
        {"joints:\n  a: [0, 0]\n", "key 'joints.a' must be a sequence of 3 numbers"},
        {"joints:\n  a: [0,0,0]\n  b: [1,0,0]\n  c: [0,1,0]\nregister: [a, b, x]\n",
         "'x' is not in 'joints'"},
        {"joints:\n  a: [0,0,0]\n  b: [1,0,0]\n  c: [0,1,0]\nscale: [a]\n",
         "key 'scale' must name exactly 2"},
        {"joints:\n  a: [0,0,0]\n  b: [1,0,0]\n  c: [0,1,0]\nunits: m\n",
         "key 'units' is not a known"},
    };
    for (const BadRig& c : cases) {
        auto r = parse_target_skeleton(c.text, "t.yml");
        ASSERT_FALSE(r.ok()) << c.text;
        EXPECT_NE(r.error().message.find(c.expect), std::string::npos) << r.error().message;
    }
}

// A 5 x 3 lattice in the plane z = 100 mm, 10 mm squares, projected at 2 px per mm.
struct Lattice {
    MeshTopology topo;
    std::vector<cv::Point3f> pos;
    std::vector<cv::Point2f> px;
};
Lattice lattice() {
    Lattice l;
    std::vector<cv::Point2i> uv;
    for (int v = 0; v < 3; ++v)
        for (int u = 0; u < 5; ++u) {
            uv.emplace_back(u, v);
            l.pos.emplace_back(10.f * float(u), 10.f * float(v), 100.f);
            l.px.emplace_back(20.f * float(u), 20.f * float(v));
        }
    l.topo = MeshTopology::from_grid(uv);
    return l;
}

TEST(Joints, ResolveByGridAndPixelAndRefuseUnknownCorners) {
    const Lattice l = lattice();
    auto rig = parse_rig(kRig, "arm.yml");
    ASSERT_TRUE(rig.ok());
    auto j = resolve_joints(*rig, l.topo, l.px, "arm.yml");
    ASSERT_TRUE(j.ok()) << j.error().message;
    EXPECT_EQ((*j)[0].uv, cv::Point2i(0, 1));
    EXPECT_EQ((*j)[1].uv, cv::Point2i(1, 0));  // pixel (20.5, 10): nearest is (20, 0) -> (1, 0)
    EXPECT_EQ((*j)[2].uv, cv::Point2i(4, 1));
    // (0, 1) has no -u neighbour: the corner itself stands in.
    EXPECT_EQ((*j)[0].u_minus, (*j)[0].vertex);

    auto no_px = resolve_joints(*rig, l.topo, {}, "arm.yml");
    ASSERT_FALSE(no_px.ok());
    EXPECT_NE(no_px.error().message.find("arm.yml: joint 'elbow': names a pixel"),
              std::string::npos)
        << no_px.error().message;
    auto off = parse_rig("joints:\n  - {name: hip, uv: [7, 1]}\n", "r.yml");
    ASSERT_TRUE(off.ok());
    auto bad = resolve_joints(*off, l.topo, l.px, "r.yml");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.error().message.find("r.yml: joint 'hip': corner (7,1) is not in the rest"),
              std::string::npos)
        << bad.error().message;
}

TEST(Joints, FrameFollowsARigidMotionAndStateIsTheWorstCorner) {
    const Lattice l = lattice();
    auto rig = parse_rig(
        "joints:\n  - {name: a, uv: [2, 1]}\n  - {name: b, uv: [0, 0], parent: a}\n", "r.yml");
    ASSERT_TRUE(rig.ok());
    auto j = resolve_joints(*rig, l.topo, l.px, "r.yml");
    ASSERT_TRUE(j.ok()) << j.error().message;
    std::vector<VertexState> st(l.pos.size(), VertexState::triangulated);
    const auto rest = compute_joints(*j, l.pos, st);
    // At rest: x along +u (camera x), z = u x v (camera z), a proper rotation.
    EXPECT_NEAR(rest[0].frame(0, 0), 1, 1e-12);
    EXPECT_NEAR(rest[0].frame(2, 2), 1, 1e-12);
    EXPECT_NEAR(cv::determinant(rest[0].frame), 1, 1e-12);
    EXPECT_NEAR(rest[0].pos_mm.x, 20, 1e-12);

    // Move the lattice rigidly: positions and frames follow exactly.
    cv::Matx33d r;
    cv::Rodrigues(cv::Vec3d(0.3, -0.5, 0.2), r);
    const cv::Vec3d t(5, -7, 30);
    std::vector<cv::Point3f> moved;
    for (const cv::Point3f& p : l.pos) {
        const cv::Vec3d q = r * cv::Vec3d(p.x, p.y, p.z) + t;
        moved.emplace_back(float(q[0]), float(q[1]), float(q[2]));
    }
    const auto now = compute_joints(*j, moved, st);
    const cv::Matx33d expect = r * rest[0].frame;
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
            EXPECT_NEAR(now[0].frame(a, b), expect(a, b), 1e-6);
    EXPECT_NEAR(now[1].pos_mm.x, moved[0].x, 1e-12);

    // A hidden neighbour makes the joint hidden; a corner not used does not.
    st[size_t(l.topo.neighbours[(*j)[0].vertex][1])] = VertexState::interpolated;  // +v of a
    st[14] = VertexState::lost;                                                    // (4, 2)
    const auto hidden = compute_joints(*j, l.pos, st);
    EXPECT_EQ(hidden[0].state, VertexState::interpolated);
    EXPECT_EQ(hidden[1].state, VertexState::triangulated);
}

TEST(Overlay, FrameZeroDrawsGridLabels) {
    const Lattice l = lattice();
    const cv::Mat grey(80, 120, CV_8UC1, cv::Scalar(0));
    std::vector<cv::Point2f> px;
    for (const cv::Point2f& p : l.px)
        px.emplace_back(p.x + 10, p.y + 20);
    const std::vector<uint8_t> found(px.size(), 1);
    const std::vector<VertexState> st(px.size(), VertexState::triangulated);
    cv::Mat plain, labelled;
    OverlayOptions o;
    o.legend = false;
    draw_overlay(grey, l.topo, px, found, st, o, plain);
    o.labels = true;
    draw_overlay(grey, l.topo, px, found, st, o, labelled);
    cv::Mat diff;
    cv::absdiff(plain, labelled, diff);
    // Labels are drawn up and to the right of each corner.
    EXPECT_GT(cv::countNonZero(diff.reshape(1)), 100);
}

}  // namespace
