// SPDX-License-Identifier: Apache-2.0
// `skincap export` end to end on a reconstructed simulated take: every file written, the point
// cache equal to the PLY frames in the documented axes, hidden vertices at their filled position
// with their state in the side file, the joint named by pixel resolved to its corner, the take's
// name and frame rate carried along, OBJ read by a real reader (meshio), a target skeleton's scale
// applied; bad input (a missing frame, a changed topology, an unknown corner, an existing output)
// refused with the file named, a non-zero exit and no output left behind.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "export_fixture.hpp"
#include "skincap/core/anim/export.hpp"
#include "skincap/core/io/ply.hpp"

namespace {

namespace fs = std::filesystem;
using namespace skincap;
using skincap::test::ProgramRun;
using skincap::test::quoted;
using skincap::test::run_skincap;

class ExportCommand : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        in_ = skincap::test::make_export_input("skincap-export", 20);
        ASSERT_TRUE(in_.error.empty()) << in_.error;
    }
    static void TearDownTestSuite() { skincap::test::remove_export_input(in_); }
    static skincap::test::ExportInput in_;
};
skincap::test::ExportInput ExportCommand::in_;

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

cv::Point3f to_export(const cv::Point3f& p) {
    return {p.x, -p.y, -p.z};
}

TEST_F(ExportCommand, WritesCageCacheStatesJointsAndBvh) {
    const fs::path out = in_.tmp / "export";
    const ProgramRun run = run_skincap("export --in " + quoted(in_.recon) + " --rig " +
                                       quoted(in_.rig) + " --out " + quoted(out));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    // The take's name (recorded by reconstruct) names the files; the rate comes from the capture
    // times of the 60 Hz simulated trigger.
    EXPECT_NE(run.output.find("of 'armtake' at 60 Hz"), std::string::npos) << run.output;
    for (const char* f :
         {"armtake.obj", "armtake.pc2", "armtake.states.csv", "armtake.subd.obj",
          "armtake.subd.pc2", "armtake.bvh", "armtake.joints.csv", "armtake.export.yml"})
        EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_FALSE(fs::exists(out.string() + ".partial"));

    auto pc = core::read_pc2(out / "armtake.pc2");
    ASSERT_TRUE(pc.ok()) << pc.error().message;
    ASSERT_EQ(pc->samples.size(), in_.frames);
    EXPECT_EQ(pc->start_frame, 1.f);
    const auto states = skincap::test::read_csv(out / "armtake.states.csv");
    ASSERT_EQ(states.size(), in_.frames + 1);
    EXPECT_EQ(states[0], (std::vector<std::string>{"frame", "capture_ns", "states"}));
    // The cage: the last frame's vertices that are in a quad, in PLY order.
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06zu.ply", in_.frames - 1);
    auto last = core::read_ply(in_.recon / name);
    ASSERT_TRUE(last.ok());
    std::vector<uint8_t> in_quad(last->pos_mm.size(), 0);
    for (const auto& q : last->topology->quads)
        for (uint32_t v : q)
            in_quad[v] = 1;
    std::vector<uint32_t> cage;
    for (uint32_t v = 0; v < in_quad.size(); ++v)
        if (in_quad[v])
            cage.push_back(v);
    ASSERT_EQ(pc->points, cage.size());
    size_t hidden = 0;
    for (size_t f = 0; f < in_.frames; ++f) {
        std::snprintf(name, sizeof name, "frame_%06zu.ply", f);
        auto m = core::read_ply(in_.recon / name);
        ASSERT_TRUE(m.ok());
        ASSERT_EQ(states[f + 1][2].size(), cage.size());
        for (size_t k = 0; k < cage.size(); ++k) {
            const cv::Point3f p = pc->samples[f][k];
            ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
            if (cage[k] < m->pos_mm.size()) {
                EXPECT_EQ(p, to_export(m->pos_mm[cage[k]])) << f << " " << k;
                EXPECT_EQ(states[f + 1][2][k], char('0' + int(m->state[cage[k]])));
                hidden += m->state[cage[k]] != core::VertexState::triangulated;
            } else {
                EXPECT_EQ(states[f + 1][2][k], '4');  // not yet in the lattice
            }
        }
    }
    EXPECT_GT(hidden, 0u) << "the occlusion scenario hides some corners";

    // Joints: five per frame; the elbow (given by pixel) is its corner.
    const auto joints = skincap::test::read_csv(out / "armtake.joints.csv");
    ASSERT_EQ(joints.size(), 1 + 5 * in_.frames);
    auto f0 = core::read_ply(in_.recon / "frame_000000.ply");
    ASSERT_TRUE(f0.ok());
    for (size_t k = 0; k < 5; ++k) {
        const auto& row = joints[1 + k];
        uint32_t v = 0;
        while (f0->topology->grid_uv[v] != in_.joint_uv[k])
            ++v;
        const cv::Point3f e = to_export(f0->pos_mm[v]);
        EXPECT_NEAR(std::stod(row[3]), e.x, 1e-4) << row[1];
        EXPECT_NEAR(std::stod(row[4]), e.y, 1e-4) << row[1];
        EXPECT_NEAR(std::stod(row[5]), e.z, 1e-4) << row[1];
    }
    const std::string bvh = slurp(out / "armtake.bvh");
    EXPECT_EQ(bvh.rfind("HIERARCHY\nROOT shoulder\n", 0), 0u);
    EXPECT_NE(bvh.find("Frames: " + std::to_string(in_.frames) + "\n"), std::string::npos);
    EXPECT_NE(bvh.find("Frame Time: 0.016666667\n"), std::string::npos) << bvh.substr(0, 2000);
    EXPECT_EQ(bvh.find("nan"), std::string::npos);
    const std::string meta = slurp(out / "armtake.export.yml");
    EXPECT_NE(meta.find("units: millimetres"), std::string::npos);
    EXPECT_NE(meta.find("take: \"armtake\""), std::string::npos);

    // A real OBJ reader sees the same vertices and quads.
    const std::string cmd =
        "/usr/bin/python3 -c \"import meshio, sys; m = meshio.read(sys.argv[1]); "
        "print(len(m.points), sum(len(c.data) for c in m.cells if c.type == "
        "'quad'), repr(float(m.points[0][0])), repr(float(m.points[-1][2])))\" " +
        quoted(out / "armtake.obj") + " 2>&1";
    FILE* p = ::popen(cmd.c_str(), "r");
    ASSERT_NE(p, nullptr);
    char buf[512] = {};
    const size_t n = std::fread(buf, 1, sizeof buf - 1, p);
    ::pclose(p);
    std::istringstream ls(std::string(buf, n));
    size_t points = 0, quads = 0;
    double x0 = 0, zl = 0;
    ls >> points >> quads >> x0 >> zl;
    ASSERT_TRUE(bool(ls)) << buf;
    EXPECT_EQ(points, cage.size());
    EXPECT_EQ(quads, last->topology->quads.size());
    EXPECT_EQ(float(x0), pc->samples[0][0].x);
    EXPECT_EQ(float(zl), pc->samples[0].back().z);
    auto sub = core::read_pc2(out / "armtake.subd.pc2");
    ASSERT_TRUE(sub.ok());
    EXPECT_GT(sub->points, 4 * cage.size());
}

TEST_F(ExportCommand, RegistersAndScalesToATargetSkeleton) {
    // Target: the capture's own rest joints (export frame) turned a quarter about Y, twice as big.
    auto f0 = core::read_ply(in_.recon / "frame_000000.ply");
    ASSERT_TRUE(f0.ok());
    const fs::path target = in_.tmp / "target.yml";
    {
        std::ofstream t(target);
        t.precision(9);
        t << "joints:\n";
        const char* names[3] = {"shoulder", "upper_arm", "elbow"};
        for (size_t k = 0; k < 3; ++k) {
            uint32_t v = 0;
            while (f0->topology->grid_uv[v] != in_.joint_uv[k])
                ++v;
            const cv::Point3f e = to_export(f0->pos_mm[v]);
            t << "  " << names[k] << ": [" << 2 * e.z << ", " << 2 * e.y + 900 << ", " << -2 * e.x
              << "]\n";
        }
    }
    const fs::path out = in_.tmp / "export-scaled";
    const ProgramRun run = run_skincap("export --in " + quoted(in_.recon) + " --rig " +
                                       quoted(in_.rig) + " --target " + quoted(target) +
                                       " --format bvh --name scaled --out " + quoted(out));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("scale 2.000000"), std::string::npos) << run.output;
    EXPECT_NE(run.output.find("registered to"), std::string::npos) << run.output;
    EXPECT_TRUE(fs::exists(out / "scaled.bvh"));
    EXPECT_FALSE(fs::exists(out / "scaled.obj"));  // --format bvh only
}

TEST_F(ExportCommand, BadInputIsRefusedNamingTheFile) {
    auto expect_refused = [&](const std::string& args, const std::string& what) {
        const fs::path out = in_.tmp / "refused";
        const ProgramRun run = run_skincap("export " + args + " --out " + quoted(out));
        EXPECT_NE(run.exit_code, 0) << args;
        EXPECT_NE(run.output.find(what), std::string::npos) << run.output;
        EXPECT_FALSE(fs::exists(out));
        EXPECT_FALSE(fs::exists(out.string() + ".partial"));
    };
    const std::string rig = " --rig " + quoted(in_.rig);
    // A missing frame.
    const fs::path gap = in_.tmp / "mesh-gap";
    fs::copy(in_.recon, gap, fs::copy_options::recursive);
    fs::remove(gap / "frame_000003.ply");
    expect_refused("--in " + quoted(gap) + rig, "frame_000003.ply: missing");
    // A frame of another topology (frame 0 of a different lattice).
    const fs::path other = in_.tmp / "mesh-other";
    fs::copy(in_.recon, other, fs::copy_options::recursive);
    {
        auto m = core::read_ply(other / "frame_000004.ply");
        ASSERT_TRUE(m.ok());
        auto t = std::make_shared<core::MeshTopology>(*m->topology);
        std::swap(t->grid_uv[0], t->grid_uv[1]);
        m->topology = t;
        ASSERT_TRUE(core::write_ply(other / "frame_000004.ply", *m).ok());
    }
    expect_refused("--in " + quoted(other) + rig, "frame_000004.ply: vertex 0 is");
    // A rig corner the lattice lacks.
    const fs::path bad_rig = in_.tmp / "bad_rig.yml";
    std::ofstream(bad_rig) << "joints:\n  - {name: hip, uv: [900, 900]}\n";
    expect_refused("--in " + quoted(in_.recon) + " --rig " + quoted(bad_rig),
                   "bad_rig.yml: joint 'hip': corner (900,900)");
    std::ofstream(bad_rig) << "joints:\n  - {name: hip, uv: [1, 1], mass: 3}\n";
    expect_refused("--in " + quoted(in_.recon) + " --rig " + quoted(bad_rig),
                   "bad_rig.yml: key 'joints[0].mass' is not a known key");
    // An existing output is not replaced without --force.
    const fs::path out = in_.tmp / "exists";
    fs::create_directories(out);
    const ProgramRun run =
        run_skincap("export --in " + quoted(in_.recon) + rig + " --out " + quoted(out));
    EXPECT_NE(run.exit_code, 0);
    EXPECT_NE(run.output.find("exists"), std::string::npos) << run.output;
}

}  // namespace
