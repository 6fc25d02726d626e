// SPDX-License-Identifier: Apache-2.0
// Blender 3.4 (Debian), headless, as the reader of `skincap export`: the OBJ imported with a Mesh
// Cache modifier on the PC2 gives, at several frames, the vertex positions of the PLY frames, and
// the imported BVH's bones sit on skincap's joints; both within 0.01 mm, in the documented axes
// (export frame Y-up; Blender's default import turns it to Z-up: (x, y, z) -> (x, -z, y)).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/core.hpp>

#include "export_fixture.hpp"
#include "skincap/core/io/ply.hpp"

namespace {

namespace fs = std::filesystem;
using namespace skincap;
using skincap::test::ProgramRun;
using skincap::test::quoted;
using skincap::test::run_skincap;

constexpr double kToleranceMm = 0.01;

// Pulls the numbers of a JSON array of arrays out of `text` after `key` (the file is the script's
// own output: flat lists of floats, no nesting surprises).
std::vector<cv::Point3d> triples(const std::string& text, size_t from, size_t to) {
    std::vector<cv::Point3d> out;
    std::vector<double> v;
    size_t i = from;
    while (i < to) {
        const char c = text[i];
        if (c == '-' || (c >= '0' && c <= '9')) {
            size_t used = 0;
            v.push_back(std::stod(text.substr(i, 40), &used));
            i += used;
            if (v.size() == 3) {
                out.emplace_back(v[0], v[1], v[2]);
                v.clear();
            }
        } else {
            ++i;
        }
    }
    return out;
}

// Skincap's export frame (Y-up) in Blender's world after the default axis conversion.
cv::Point3d blender_world(double x, double y, double z) {
    return {x, -z, y};
}

TEST(ExportInBlender, MeshCacheAndBvhMatchSkincapWithin10Micrometres) {
    const size_t frames = 20;  // the occlusion hides corners in frames 16 and 17
    skincap::test::ExportInput in = skincap::test::make_export_input("skincap-blender", frames);
    ASSERT_TRUE(in.error.empty()) << in.error;
    const fs::path out = in.tmp / "export";
    const ProgramRun exp = run_skincap("export --in " + quoted(in.recon) + " --rig " +
                                       quoted(in.rig) + " --format obj,bvh --out " + quoted(out));
    ASSERT_EQ(exp.exit_code, 0) << exp.output;
    const fs::path json = in.tmp / "blender.json";
    const std::string pick = "0,1,16,19";
    const std::string cmd =
        std::string("'") + SKINCAP_BLENDER + "' -b --factory-startup --python " +
        quoted(fs::path(SKINCAP_SOURCE_DIR) / "tests/tools/blender_check.py") + " -- --obj " +
        quoted(out / "armtake.obj") + " --pc2 " + quoted(out / "armtake.pc2") + " --bvh " +
        quoted(out / "armtake.bvh") + " --frames " + pick + " --out " + quoted(json) + " 2>&1";
    FILE* p = ::popen(cmd.c_str(), "r");
    ASSERT_NE(p, nullptr);
    std::string log;
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;)
        log.append(buf, n);
    ASSERT_EQ(::pclose(p), 0) << log;
    std::ifstream jf(json);
    std::stringstream ss;
    ss << jf.rdbuf();
    const std::string j = ss.str();
    ASSERT_FALSE(j.empty()) << log;

    // Frame rate: the BVH's Frame Time set Blender's scene to the take's 60 Hz.
    const size_t fps_at = j.find("\"fps\": ");
    ASSERT_NE(fps_at, std::string::npos) << j.substr(0, 400);
    EXPECT_NEAR(std::stod(j.substr(fps_at + 7, 30)), 60.0, 1e-3);

    // Mesh: Blender's evaluated vertices against the PLY frames in the documented axes.
    const auto cage_in_quad = [&](const core::MeshFrame& last) {
        std::vector<uint32_t> cage;
        std::vector<uint8_t> used(last.pos_mm.size(), 0);
        for (const auto& q : last.topology->quads)
            for (uint32_t v : q)
                used[v] = 1;
        for (uint32_t v = 0; v < used.size(); ++v)
            if (used[v])
                cage.push_back(v);
        return cage;
    };
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06zu.ply", frames - 1);
    auto last = core::read_ply(in.recon / name);
    ASSERT_TRUE(last.ok());
    const std::vector<uint32_t> cage = cage_in_quad(*last);
    const auto joints_csv = skincap::test::read_csv(out / "armtake.joints.csv");
    double max_mesh = 0, max_joint = 0;
    size_t compared_vertices = 0, compared_joints = 0;
    const size_t mesh_at = j.find("\"mesh\": {"), joints_at = j.find("\"joints\": {");
    ASSERT_NE(mesh_at, std::string::npos);
    ASSERT_NE(joints_at, std::string::npos);
    for (const std::string& f :
         {std::string("0"), std::string("1"), std::string("16"), std::string("19")}) {
        const size_t fi = std::stoul(f);
        // This frame's list inside "mesh": from "\"f\": [" to the matching "]]".
        const size_t a = j.find("\"" + f + "\": [", mesh_at);
        ASSERT_NE(a, std::string::npos);
        const size_t b = j.find("]]", a);
        const auto verts = triples(j, j.find('[', a), b);
        ASSERT_EQ(verts.size(), cage.size()) << "Blender's mesh has another vertex count";
        std::snprintf(name, sizeof name, "frame_%06zu.ply", fi);
        auto m = core::read_ply(in.recon / name);
        ASSERT_TRUE(m.ok());
        for (size_t k = 0; k < cage.size(); ++k) {
            if (cage[k] >= m->pos_mm.size())
                continue;  // not yet in the lattice
            const cv::Point3f& c = m->pos_mm[cage[k]];
            const cv::Point3d e = blender_world(c.x, -c.y, -c.z);
            max_mesh = std::max(max_mesh, cv::norm(verts[k] - e));
            ++compared_vertices;
        }
        // Joints: each bone head against joints.csv.
        const size_t ja = j.find("\"" + f + "\": {", joints_at);
        ASSERT_NE(ja, std::string::npos);
        const size_t jb = j.find('}', ja);
        for (const auto& row : joints_csv) {
            if (row[0] != f)
                continue;
            const size_t at = j.find("\"" + row[1] + "\": [", ja);
            ASSERT_TRUE(at != std::string::npos && at < jb) << row[1];
            const auto got = triples(j, j.find('[', at), j.find(']', at));
            ASSERT_EQ(got.size(), 1u);
            const cv::Point3d e =
                blender_world(std::stod(row[3]), std::stod(row[4]), std::stod(row[5]));
            max_joint = std::max(max_joint, cv::norm(got[0] - e));
            ++compared_joints;
        }
    }
    std::printf(
        "Blender %s: %zu vertex positions, max deviation %.6f mm; %zu joint positions, "
        "max deviation %.6f mm\n",
        j.substr(j.find("\"blender\": \"") + 12, 5).c_str(), compared_vertices, max_mesh,
        compared_joints, max_joint);
    EXPECT_GT(compared_vertices, 4 * cage.size() / 2);
    EXPECT_EQ(compared_joints, 4u * 5u);
    EXPECT_LE(max_mesh, kToleranceMm);
    EXPECT_LE(max_joint, kToleranceMm);
    skincap::test::remove_export_input(in);
}

}  // namespace
