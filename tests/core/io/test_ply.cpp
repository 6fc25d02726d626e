// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/io/ply.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "../temp_dir.hpp"

namespace skincap::core {
namespace {

namespace fs = std::filesystem;

struct TempDir : skincap::test::TempDir {
    TempDir() : skincap::test::TempDir("skincap_ply"), path(skincap::test::TempDir::path()) {}
    const fs::path path;
};

MeshFrame make_frame() {
    std::vector<cv::Point2i> uv;
    for (int v = -2; v <= 3; ++v)
        for (int u = 0; u < 7; ++u)
            if (!(u == 3 && v == 1))
                uv.push_back({u, v});  // a hole
    MeshFrame f;
    f.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(uv));
    f.frame_index = 42;
    f.capture_ns = 1234567890123;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<float> d(-200.f, 200.f);
    for (size_t i = 0; i < uv.size(); ++i) {
        f.pos_mm.push_back({d(rng), d(rng), 1000.f + d(rng)});
        f.state.push_back(VertexState(i % 4));
    }
    f.update_report();
    return f;
}

// A sleeve closed on itself: 8 around (u, period 8: quads between u = 7 and u = 0) by 4 along.
MeshFrame make_sleeve_frame() {
    std::vector<cv::Point2i> uv;
    for (int u = 0; u < 8; ++u)
        for (int v = 0; v < 4; ++v)
            uv.push_back({u, v});
    MeshFrame f;
    f.topology = std::make_shared<MeshTopology>(MeshTopology::from_grid(uv, {8, 0}));
    f.frame_index = 7;
    f.capture_ns = 99;
    for (size_t i = 0; i < uv.size(); ++i) {
        const double a = 2 * M_PI * uv[i].x / 8;
        f.pos_mm.push_back({float(40 * std::cos(a)), float(40 * std::sin(a)), float(5 * uv[i].y)});
        f.state.push_back(VertexState(i % 4));
    }
    f.update_report();
    return f;
}

std::string file_bytes(const fs::path& p) {
    std::ifstream is(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(is)), {});
}

TEST(Ply, RoundTripsExactly) {
    TempDir tmp;
    const MeshFrame f = make_frame();
    ASSERT_TRUE(write_ply(tmp.path / "f.ply", f).ok());
    EXPECT_FALSE(fs::exists(tmp.path / "f.ply.tmp"));
    auto r = read_ply(tmp.path / "f.ply");
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(r->frame_index, 42u);
    EXPECT_EQ(r->capture_ns, 1234567890123);
    ASSERT_EQ(r->pos_mm.size(), f.pos_mm.size());
    for (size_t i = 0; i < f.pos_mm.size(); ++i) {
        EXPECT_EQ(r->pos_mm[i], f.pos_mm[i]);
        EXPECT_EQ(r->state[i], f.state[i]);
        EXPECT_EQ(r->topology->grid_uv[i], f.topology->grid_uv[i]);
    }
    EXPECT_EQ(r->topology->quads, f.topology->quads);
    // 7x6 grid minus one vertex: 6*5 quads minus the 4 that touch the hole.
    EXPECT_EQ(f.topology->quads.size(), 26u);
    EXPECT_EQ(r->topology->period, cv::Point2i(0, 0));
    // An open topology's file has no period line: byte for byte as before the period existed.
    EXPECT_EQ(file_bytes(tmp.path / "f.ply").find("skincap_period"), std::string::npos);
}

TEST(Ply, PeriodicTopologyRoundTripsWithItsSeam) {
    TempDir tmp;
    const MeshFrame f = make_sleeve_frame();
    ASSERT_EQ(f.topology->quads.size(), 8u * 3u);  // 7 x 3 open, 8 x 3 closed
    ASSERT_TRUE(write_ply(tmp.path / "s.ply", f).ok());
    const std::string bytes = file_bytes(tmp.path / "s.ply");
    EXPECT_NE(bytes.find("comment skincap_period 8 0\n"), std::string::npos);
    auto r = read_ply(tmp.path / "s.ply");
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(r->topology->period, cv::Point2i(8, 0));
    EXPECT_EQ(r->topology->grid_uv, f.topology->grid_uv);
    EXPECT_EQ(r->topology->quads, f.topology->quads);
    EXPECT_EQ(r->topology->neighbours, f.topology->neighbours);  // across the seam
    EXPECT_EQ(r->topology->neighbours[0][2], 7 * 4);             // -u of (0, 0) is (7, 0)
    EXPECT_EQ(r->pos_mm, f.pos_mm);
    EXPECT_EQ(r->state, f.state);

    auto fails_with = [&](const std::string& line, const std::string& what) {
        std::string b = bytes;
        b.replace(b.find("comment skincap_period 8 0"), 26, line);
        auto p = parse_ply(b, "x.ply");
        ASSERT_FALSE(p.ok()) << line;
        EXPECT_NE(p.error().message.find(what), std::string::npos) << p.error().message;
    };
    fails_with("comment skincap_period 2 0", "skincap_period must be");
    fails_with("comment skincap_period 8 -1", "skincap_period must be");
    fails_with("comment skincap_period 8", "skincap_period must be");
    fails_with("comment skincap_period x 0", "skincap_period must be");
    // Period 4: (4, v) and (0, v) are the same corner.
    fails_with("comment skincap_period 4 0", "appear twice");
}

// A real reader from Debian (python3-meshio) must read the same vertices, properties and quads.
void expect_meshio_reads(const MeshFrame& f) {
    TempDir tmp;
    ASSERT_TRUE(write_ply(tmp.path / "f.ply", f).ok());
    const fs::path script = tmp.path / "read.py", out = tmp.path / "out.txt";
    std::ofstream(script)
        << "import meshio, sys\n"
           "m = meshio.read(sys.argv[1])\n"
           "q = [c.data for c in m.cells if c.type == 'quad'][0]\n"
           "with open(sys.argv[2], 'w') as o:\n"
           "  o.write(f'{len(m.points)} {len(q)}\\n')\n"
           "  for i, p in enumerate(m.points):\n"
           "    o.write('%.6f %.6f %.6f %d %d %d\\n' % (p[0], p[1], p[2], "
           "m.point_data['u'][i], m.point_data['v'][i], m.point_data['state'][i]))\n"
           "  for c in q: o.write(' '.join(str(int(x)) for x in c) + '\\n')\n";
    const std::string cmd = "/usr/bin/python3 " + script.string() + " " +
                            (tmp.path / "f.ply").string() + " " + out.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream in(out);
    size_t nv = 0, nq = 0;
    in >> nv >> nq;
    ASSERT_EQ(nv, f.pos_mm.size());
    ASSERT_EQ(nq, f.topology->quads.size());
    for (size_t i = 0; i < nv; ++i) {
        double x, y, z;
        int u, v, s;
        in >> x >> y >> z >> u >> v >> s;
        EXPECT_NEAR(x, f.pos_mm[i].x, 1e-4);
        EXPECT_NEAR(y, f.pos_mm[i].y, 1e-4);
        EXPECT_NEAR(z, f.pos_mm[i].z, 1e-4);
        EXPECT_EQ(u, f.topology->grid_uv[i].x);
        EXPECT_EQ(v, f.topology->grid_uv[i].y);
        EXPECT_EQ(s, int(f.state[i]));
    }
    for (size_t k = 0; k < nq; ++k)
        for (int j = 0; j < 4; ++j) {
            unsigned idx;
            in >> idx;
            EXPECT_EQ(idx, f.topology->quads[k][j]);
        }
}

bool have_meshio() {
    return std::system("/usr/bin/python3 -c 'import meshio' 2>/dev/null") == 0;
}

TEST(Ply, ReadBackByMeshio) {
    if (!have_meshio())
        GTEST_SKIP() << "python3-meshio not installed (scripts/install-deps.sh installs it)";
    expect_meshio_reads(make_frame());
    // The period line is a comment: a periodic file reads the same, seam quads included.
    expect_meshio_reads(make_sleeve_frame());
}

TEST(Ply, RejectsMalformedFilesWithTheReason) {
    const MeshFrame f = make_frame();
    TempDir tmp;
    ASSERT_TRUE(write_ply(tmp.path / "f.ply", f).ok());
    std::ifstream is(tmp.path / "f.ply", std::ios::binary);
    const std::string good((std::istreambuf_iterator<char>(is)), {});
    auto fails_with = [](const std::string& bytes, const std::string& what) {
        auto r = parse_ply(bytes, "x.ply");
        ASSERT_FALSE(r.ok()) << what;
        EXPECT_NE(r.error().message.find("x.ply"), std::string::npos);
        EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
    };
    fails_with("hello", "no 'ply' magic");
    fails_with(good.substr(0, good.size() - 5), "truncated face data");
    fails_with(good + "x", "trailing bytes");
    std::string ascii = good;
    ascii.replace(ascii.find("binary_little_endian"), 20, "ascii               ");
    fails_with(ascii, "format must be");
    std::string bad_state = good;
    bad_state[good.find("end_header\n") + 11 + 20] = 9;  // first vertex's state
    fails_with(bad_state, "state 9 out of range");
    fails_with(
        std::string("ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
                    "end_header\n") +
            std::string(4, '\0'),
        "vertex properties must be");
    EXPECT_EQ(read_ply(tmp.path / "missing.ply").error().code, Errc::not_found);
}

}  // namespace
}  // namespace skincap::core
