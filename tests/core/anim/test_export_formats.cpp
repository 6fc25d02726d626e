// SPDX-License-Identifier: Apache-2.0
// The export formats (core/export.hpp) and a whole sequence's export (core/sequence.hpp): PC2's
// byte layout read back, OBJ's lines, BVH reread with its own forward kinematics giving back the
// joint positions, the ZXY Euler decomposition, and the sequence reader's refusals (a gap, a
// changed topology, a corner the rig names that the lattice lacks), each naming the file.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/calib3d.hpp>

#include "../temp_dir.hpp"
#include "skincap/core/anim/export.hpp"
#include "skincap/core/anim/sequence.hpp"
#include "skincap/core/io/ply.hpp"

namespace {

namespace fs = std::filesystem;
using namespace skincap;
using namespace skincap::core;
using skincap::test::TempDir;

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

TEST(Pc2, ByteLayoutAndReadBack) {
    TempDir dir("pc2");
    PointCache c;
    c.points = 2;
    c.start_frame = 1;
    c.sample_rate = 1;
    c.samples = {{{1, 2, 3}, {4, 5, 6}}, {{-1.5f, 0, 1e-3f}, {7, 8, 9}}};
    ASSERT_TRUE(write_pc2(dir.path() / "a.pc2", c).ok());
    const std::string b = slurp(dir.path() / "a.pc2");
    ASSERT_EQ(b.size(), 32u + 2 * 2 * 12);
    EXPECT_EQ(std::memcmp(b.data(), "POINTCACHE2\0", 12), 0);
    auto i32 = [&](size_t at) {
        int32_t v;
        std::memcpy(&v, b.data() + at, 4);
        return v;
    };
    auto f32 = [&](size_t at) {
        float v;
        std::memcpy(&v, b.data() + at, 4);
        return v;
    };
    EXPECT_EQ(i32(12), 1);  // version
    EXPECT_EQ(i32(16), 2);  // points
    EXPECT_EQ(f32(20), 1.f);
    EXPECT_EQ(f32(24), 1.f);
    EXPECT_EQ(i32(28), 2);         // samples
    EXPECT_EQ(f32(32), 1.f);       // sample 0, point 0, x
    EXPECT_EQ(f32(32 + 12), 4.f);  // point 1
    EXPECT_EQ(f32(32 + 24), -1.5f);
    auto back = read_pc2(dir.path() / "a.pc2");
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_EQ(back->samples, c.samples);
    EXPECT_FALSE(fs::exists(dir.path() / "a.pc2.tmp"));
    // A sample of the wrong size or a NaN is refused and nothing is written.
    c.samples[1].pop_back();
    EXPECT_FALSE(write_pc2(dir.path() / "b.pc2", c).ok());
    EXPECT_FALSE(fs::exists(dir.path() / "b.pc2"));
    c.samples[1].push_back({std::nanf(""), 0, 0});
    EXPECT_FALSE(write_pc2(dir.path() / "b.pc2", c).ok());
    // Truncated files are refused with the name.
    auto cut = parse_pc2(b.substr(0, b.size() - 1), "cut.pc2");
    ASSERT_FALSE(cut.ok());
    EXPECT_EQ(cut.error().message.rfind("cut.pc2", 0), 0u);
}

TEST(Obj, QuadsWithUvsCountFromOne) {
    TempDir dir("obj");
    ObjFile o;
    o.comments = {"hello"};
    o.object = "cage";
    o.pos = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0.1f, 1, 0}};
    o.uv = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    o.quads = {{0, 1, 2, 3}};
    ASSERT_TRUE(write_obj(dir.path() / "a.obj", o).ok());
    EXPECT_EQ(slurp(dir.path() / "a.obj"),
              "# hello\no cage\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0.1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
              "vt 0 1\ns 1\nf 1/1 2/2 3/3 4/4\n");
    o.quads = {{0, 1, 2, 4}};
    EXPECT_FALSE(write_obj(dir.path() / "b.obj", o).ok());
}

TEST(Euler, ZxyRoundTripAndOrder) {
    for (const cv::Vec3d& e :
         {cv::Vec3d(10, 20, 30), cv::Vec3d(-170, 80, 5), cv::Vec3d(0, -45, 179)}) {
        const cv::Vec3d back = euler_zxy_deg(rotation_zxy_deg(e));
        for (int i = 0; i < 3; ++i)
            EXPECT_NEAR(back[i], e[i], 1e-9);
    }
    // Order: Rz * Rx * Ry, so a pure Y turn moves x towards -z.
    const cv::Matx33d ry = rotation_zxy_deg({0, 0, 90});
    EXPECT_NEAR((ry * cv::Vec3d(1, 0, 0))[2], -1, 1e-12);
    const cv::Matx33d c = camera_to_export();
    EXPECT_EQ(c * cv::Vec3d(1, 2, 3), cv::Vec3d(1, -2, -3));
    EXPECT_DOUBLE_EQ(cv::determinant(c), 1.0);
}

// A minimal BVH reader with forward kinematics: the joint positions a reader computes.
struct BvhRead {
    std::vector<std::string> names;
    std::vector<int> parent;
    std::vector<cv::Vec3d> offset;
    std::vector<std::vector<double>> frames;
    double frame_time = 0;
};
BvhRead read_bvh(const std::string& text) {
    std::istringstream in(text);
    BvhRead b;
    std::vector<int> stack;
    std::string tok;
    bool end_site = false;
    while (in >> tok) {
        if (tok == "ROOT" || tok == "JOINT") {
            std::string n;
            in >> n;
            b.names.push_back(n);
            b.parent.push_back(stack.empty() ? -1 : stack.back());
            b.offset.emplace_back();
        } else if (tok == "End") {
            in >> tok;
            end_site = true;
        } else if (tok == "{") {
            stack.push_back(end_site ? -2 : int(b.names.size()) - 1);
        } else if (tok == "}") {
            stack.pop_back();
            end_site = false;
        } else if (tok == "OFFSET") {
            cv::Vec3d o;
            in >> o[0] >> o[1] >> o[2];
            if (!end_site)
                b.offset.back() = o;
        } else if (tok == "CHANNELS") {
            int n;
            in >> n;
            EXPECT_EQ(n, 6);
            for (int i = 0; i < n; ++i)
                in >> tok;
        } else if (tok == "MOTION") {
            size_t frames = 0;
            in >> tok >> frames >> tok >> tok >> b.frame_time;
            for (size_t f = 0; f < frames; ++f) {
                std::vector<double> row(b.names.size() * 6);
                for (double& v : row)
                    in >> v;
                b.frames.push_back(row);
            }
        }
    }
    return b;
}
// World positions of frame f (joints listed depth first, parents first).
std::vector<cv::Vec3d> forward(const BvhRead& b, size_t f) {
    std::vector<cv::Vec3d> pos(b.names.size());
    std::vector<cv::Matx33d> rot(b.names.size());
    for (size_t j = 0; j < b.names.size(); ++j) {
        const double* c = &b.frames[f][j * 6];
        const cv::Vec3d t(c[0], c[1], c[2]);
        const cv::Matx33d r = rotation_zxy_deg({c[3], c[4], c[5]});
        if (b.parent[j] < 0) {
            pos[j] = t;
            rot[j] = r;
        } else {
            const size_t p = size_t(b.parent[j]);
            pos[j] = pos[p] + rot[p] * t;
            rot[j] = rot[p] * r;
        }
    }
    return pos;
}

TEST(Bvh, RereadGivesBackTheJointPositions) {
    TempDir dir("bvh");
    std::vector<BvhJoint> joints(3);
    joints[0] = {"root", -1, {0, 100, 0}, cv::Matx33d::eye(), {}};
    joints[1] = {"mid", 0, {0, 50, 10}, cv::Matx33d::eye(), {}};
    joints[2] = {"tip", 1, {0, 0, 20}, cv::Matx33d::eye(), {0, -5, 0}};
    std::vector<std::vector<BvhPose>> frames;
    for (int f = 0; f < 3; ++f) {
        std::vector<BvhPose> poses;
        for (size_t j = 0; j < 3; ++j) {
            cv::Matx33d r;
            cv::Rodrigues(cv::Vec3d(0.1 * f, 0.2 * double(j), -0.05 * f), r);
            const cv::Point3d p = joints[j].rest_pos_mm + cv::Point3d(f, 2.0 * f * double(j), -f);
            poses.push_back({p, r});
        }
        frames.push_back(poses);
    }
    ASSERT_TRUE(write_bvh(dir.path() / "a.bvh", joints, frames, 1.0 / 30).ok());
    const BvhRead b = read_bvh(slurp(dir.path() / "a.bvh"));
    ASSERT_EQ(b.names, (std::vector<std::string>{"root", "mid", "tip"}));
    EXPECT_EQ(b.parent, (std::vector<int>{-1, 0, 1}));
    EXPECT_NEAR(b.offset[1][1], -50, 1e-9);  // rest offsets from the parent
    EXPECT_NEAR(b.frame_time, 1.0 / 30, 1e-9);
    ASSERT_EQ(b.frames.size(), 3u);
    for (size_t f = 0; f < 3; ++f) {
        const auto pos = forward(b, f);
        for (size_t j = 0; j < 3; ++j) {
            const cv::Point3d& e = frames[f][j].pos_mm;
            EXPECT_NEAR(pos[j][0], e.x, 1e-5) << f << " " << j;
            EXPECT_NEAR(pos[j][1], e.y, 1e-5);
            EXPECT_NEAR(pos[j][2], e.z, 1e-5);
        }
    }
}

// A small sequence on disk: a 4 x 3 lattice translated 1 mm per frame; frame 2 gains a vertex.
void write_sequence(const fs::path& dir, int frames) {
    fs::create_directories(dir);
    for (int f = 0; f < frames; ++f) {
        std::vector<cv::Point2i> uv;
        for (int v = 0; v < 3; ++v)
            for (int u = 0; u < 4; ++u)
                uv.emplace_back(u, v);
        if (f >= 2)
            uv.emplace_back(4, 0);
        MeshFrame m;
        m.frame_index = uint64_t(f);
        m.capture_ns = 1000 + int64_t(f) * 40'000'000;  // 25 Hz
        m.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(uv));
        for (const cv::Point2i& g : uv)
            m.pos_mm.emplace_back(10.f * float(g.x) + float(f), 10.f * float(g.y), 500.f);
        m.state.assign(uv.size(), VertexState::triangulated);
        m.state[5] = f == 1 ? VertexState::interpolated : VertexState::triangulated;
        char name[32];
        std::snprintf(name, sizeof name, "frame_%06d.ply", f);
        ASSERT_TRUE(write_ply(dir / name, m).ok());
    }
}

TEST(Sequence, ExportsCageCacheStatesAndJoints) {
    TempDir dir("seq");
    write_sequence(dir.path() / "in", 4);
    auto seq = read_ply_sequence(dir.path() / "in");
    ASSERT_TRUE(seq.ok()) << seq.error().message;
    EXPECT_NEAR(frame_rate_hz(*seq), 25.0, 1e-9);
    ASSERT_EQ(seq->topology->vertex_count(), 13u);
    // The vertex that joins at frame 2 is absent before, at its first position.
    EXPECT_EQ(seq->state[0][12], kStateAbsent);
    EXPECT_EQ(seq->pos_mm[0][12], seq->pos_mm[2][12]);
    auto rig = parse_rig(
        "joints:\n  - {name: a, uv: [1, 1]}\n  - {name: b, uv: [3, 1], parent: a}\n", "rig.yml");
    ASSERT_TRUE(rig.ok());
    ExportOptions o;
    o.name = "t";
    o.fps = 25;
    fs::create_directories(dir.path() / "out");
    auto r = export_sequence(*seq, *rig, "rig.yml", {}, o, dir.path() / "out");
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(r->cage_vertices, 12u);  // (4,0) is in no quad: not in the cage
    EXPECT_EQ(r->cage_quads, 6u);
    auto pc = read_pc2(dir.path() / "out" / "t.pc2");
    ASSERT_TRUE(pc.ok());
    ASSERT_EQ(pc->samples.size(), 4u);
    ASSERT_EQ(pc->points, 12u);
    // Export frame: (x, -y, -z).
    EXPECT_EQ(pc->samples[3][5], cv::Point3f(10.f + 3.f, -10.f, -500.f));
    // Faces turn towards the camera (at the origin; the lattice lies at z = -500 mm).
    {
        const std::string obj = slurp(dir.path() / "out" / "t.obj");
        std::istringstream f(obj.substr(obj.find("\nf ") + 3));
        std::array<int, 4> q{};
        char slash = 0;
        int vt = 0;
        for (int& i : q)
            f >> i >> slash >> vt;
        const cv::Point3f a = pc->samples[0][size_t(q[0] - 1)],
                          b = pc->samples[0][size_t(q[1] - 1)],
                          d = pc->samples[0][size_t(q[3] - 1)];
        EXPECT_GT((b - a).cross(d - a).z, 0.f);
    }
    const std::string states = slurp(dir.path() / "out" / "t.states.csv");
    EXPECT_NE(states.find("\n1,40001000,000002000000\n"), std::string::npos) << states;
    // Joint a sits on the hidden vertex 5 in frame 1.
    const std::string joints = slurp(dir.path() / "out" / "t.joints.csv");
    EXPECT_NE(joints.find("\n1,a,2,11,-10,-500,"), std::string::npos) << joints;
    EXPECT_NE(joints.find("\n1,b,0,31,-10,-500,"), std::string::npos) << joints;
    const BvhRead b = read_bvh(slurp(dir.path() / "out" / "t.bvh"));
    ASSERT_EQ(b.frames.size(), 4u);
    EXPECT_NEAR(b.frame_time, 0.04, 1e-12);
    const auto p3 = forward(b, 3);
    EXPECT_NEAR(p3[1][0], 33, 1e-5);
    EXPECT_NEAR(p3[1][2], -500, 1e-5);
    auto sub = read_pc2(dir.path() / "out" / "t.subd.pc2");
    ASSERT_TRUE(sub.ok());
    EXPECT_EQ(sub->points, r->subdivided_vertices);
    EXPECT_TRUE(fs::exists(dir.path() / "out" / "t.subd.obj"));
    EXPECT_NE(slurp(dir.path() / "out" / "t.export.yml").find("frame_rate_hz: 25"),
              std::string::npos);
    for (const auto& e : fs::directory_iterator(dir.path() / "out"))
        EXPECT_NE(e.path().extension(), ".tmp");

    // Registered and scaled to a target: joint b lands on the target's b, distances x2.
    auto target = parse_target_skeleton(
        "joints:\n  a: [0, 1000, 0]\n  b: [40, 1000, 0]\n  c: [0, 1020, 0]\nregister: [a, b, c]\n"
        "scale: [a, b]\n",
        "target.yml");
    ASSERT_TRUE(target.ok()) << target.error().message;
    auto rig3 = parse_rig(
        "joints:\n  - {name: a, uv: [1, 1]}\n  - {name: b, uv: [3, 1], parent: a}\n"
        "  - {name: c, uv: [1, 2], parent: a}\n",
        "rig.yml");
    ASSERT_TRUE(rig3.ok()) << rig3.error().message;
    o.target = *target;
    o.target_file = "target.yml";
    auto rs = export_sequence(*seq, *rig3, "rig.yml", {}, o, dir.path() / "out");
    ASSERT_TRUE(rs.ok()) << rs.error().message;
    EXPECT_NEAR(rs->scale, 2.0, 1e-9);
    const BvhRead bs = read_bvh(slurp(dir.path() / "out" / "t.bvh"));
    const auto q0 = forward(bs, 0);
    EXPECT_NEAR(q0[1][0], 40, 1e-5);
    EXPECT_NEAR(q0[1][1], 1000, 1e-5);
    EXPECT_NEAR(q0[2][1], 1020, 1e-5);
}

TEST(Sequence, RefusesGapsChangedTopologyAndUnknownCorners) {
    TempDir dir("seqbad");
    write_sequence(dir.path() / "gap", 4);
    fs::remove(dir.path() / "gap" / "frame_000001.ply");
    auto gap = read_ply_sequence(dir.path() / "gap");
    ASSERT_FALSE(gap.ok());
    EXPECT_NE(gap.error().message.find("frame_000001.ply: missing"), std::string::npos)
        << gap.error().message;

    write_sequence(dir.path() / "topo", 3);
    {
        MeshFrame m;
        m.frame_index = 3;
        m.topology = std::make_shared<MeshTopology>(
            MeshTopology::from_grid({{0, 0}, {1, 0}, {0, 1}, {1, 1}}));
        m.pos_mm.assign(4, {0, 0, 500});
        m.state.assign(4, VertexState::triangulated);
        ASSERT_TRUE(write_ply(dir.path() / "topo" / "frame_000003.ply", m).ok());
    }
    auto topo = read_ply_sequence(dir.path() / "topo");
    ASSERT_FALSE(topo.ok());
    EXPECT_NE(topo.error().message.find("frame_000003.ply: 4 vertices"), std::string::npos)
        << topo.error().message;

    // The same grid closed on itself (4 around) from frame 1 on: another topology.
    write_sequence(dir.path() / "period", 2);
    {
        auto f1 = read_ply(dir.path() / "period" / "frame_000001.ply");
        ASSERT_TRUE(f1.ok()) << f1.error().message;
        f1->topology =
            std::make_shared<MeshTopology>(MeshTopology::from_grid(f1->topology->grid_uv, {4, 0}));
        ASSERT_TRUE(write_ply(dir.path() / "period" / "frame_000001.ply", *f1).ok());
    }
    auto period = read_ply_sequence(dir.path() / "period");
    ASSERT_FALSE(period.ok());
    EXPECT_NE(period.error().message.find("frame_000001.ply: grid period (4,0)"), std::string::npos)
        << period.error().message;

    auto seq = read_ply_sequence(dir.path() / "gap" / "nope");
    EXPECT_FALSE(seq.ok());
    write_sequence(dir.path() / "ok", 2);
    auto good = read_ply_sequence(dir.path() / "ok");
    ASSERT_TRUE(good.ok());
    auto rig = parse_rig("joints:\n  - {name: knee, uv: [9, 9]}\n", "legs.yml");
    ASSERT_TRUE(rig.ok());
    ExportOptions o;
    o.fps = 25;
    auto r = export_sequence(*good, *rig, "legs.yml", {}, o, dir.path());
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("legs.yml: joint 'knee': corner (9,9)"), std::string::npos)
        << r.error().message;
}

}  // namespace
