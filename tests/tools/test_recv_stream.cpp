// SPDX-License-Identifier: Apache-2.0
// `skincap stream` -> `skincap recv` over 127.0.0.1, both the built program, run concurrently:
// the PLY frames that come out equal those that went in (positions within half a quantisation
// step), the JSON summary adds up, the raw recording replays to the same files, SIGTERM ends recv
// with its summary, and bad input is refused with a message naming it.
// recv listens on port 0 and prints the port it got, so runs never collide on a port; timeouts
// only bound how long a broken run may hang.
#include <signal.h>
#include <stdlib.h>  // mkdtemp
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <regex>
#include <string>
#include <thread>

#include <netinet/in.h>
#include <nlohmann/json.hpp>

#include "run_skincap.hpp"
#include "skincap/core/io/ply.hpp"

namespace {

namespace fs = std::filesystem;
using skincap::test::ProgramRun;
using skincap::test::quoted;
using skincap::test::run_skincap;

constexpr double kHalfStepMm = 1.0 / 64;  // the wire's quantisation: steps of 1/32 mm
constexpr int kFrames = 20;

using skincap::test::Background;

std::string frame_name(int i) {
    char b[32];
    std::snprintf(b, sizeof b, "frame_%06d.ply", i);
    return b;
}

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class RecvStream : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        std::string templ = (fs::temp_directory_path() / "skincap-recv-XXXXXX").string();
        ASSERT_NE(::mkdtemp(templ.data()), nullptr);
        tmp_ = templ;
        // A moving 30 x 20 grid, as `skincap reconstruct` writes it.
        std::vector<cv::Point2i> uv;
        for (int u = 0; u < 30; ++u)
            for (int v = 0; v < 20; ++v)
                uv.emplace_back(u, v);
        auto topo = std::make_shared<const skincap::core::MeshTopology>(
            skincap::core::MeshTopology::from_grid(uv));
        fs::create_directories(tmp_ / "mesh");
        for (int i = 0; i < kFrames; ++i) {
            skincap::core::MeshFrame f;
            f.frame_index = uint64_t(i);
            f.capture_ns = int64_t(i) * 16'666'667;
            f.topology = topo;
            for (size_t k = 0; k < uv.size(); ++k) {
                const double t = i * 0.1;
                f.pos_mm.emplace_back(float(uv[k].x * 6.5 + std::sin(t + uv[k].y)),
                                      float(uv[k].y * 6.5 + std::cos(t + uv[k].x)),
                                      float(950.0 + 10.0 * std::sin(t + 0.1 * double(k))));
                f.state.push_back(skincap::core::VertexState((k + size_t(i)) % 4));
            }
            ASSERT_TRUE(skincap::core::write_ply(tmp_ / "mesh" / frame_name(i), f).ok());
        }
    }
    static void TearDownTestSuite() {
        std::error_code ec;
        fs::remove_all(tmp_, ec);
    }
    static void expect_same_frames(const fs::path& out, int n) {
        for (int i = 0; i < n; ++i) {
            auto sent = skincap::core::read_ply(tmp_ / "mesh" / frame_name(i));
            auto got = skincap::core::read_ply(out / frame_name(i));
            ASSERT_TRUE(sent.ok()) << sent.error().message;
            ASSERT_TRUE(got.ok()) << got.error().message;
            EXPECT_EQ(got->frame_index, uint64_t(i));
            ASSERT_EQ(got->pos_mm.size(), sent->pos_mm.size());
            EXPECT_EQ(got->topology->grid_uv, sent->topology->grid_uv);
            EXPECT_EQ(got->topology->quads, sent->topology->quads);
            EXPECT_EQ(got->state, sent->state);
            for (size_t k = 0; k < sent->pos_mm.size(); ++k) {
                const cv::Point3f d = got->pos_mm[k] - sent->pos_mm[k];
                ASSERT_LE(std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)}),
                          kHalfStepMm + 1e-4)
                    << "frame " << i << " vertex " << k;
            }
        }
    }
    static fs::path tmp_;
};
fs::path RecvStream::tmp_;

TEST_F(RecvStream, StreamedFramesArriveAsTheSamePlyFilesAndReplay) {
    const fs::path out = tmp_ / "recv", rec = tmp_ / "stream.skcrec";
    Background recv(SKINCAP_BIN, "recv --listen 127.0.0.1:0 --out " + quoted(out) + " --frames " +
                                     std::to_string(kFrames) + " --record " + quoted(rec));
    const int port = recv.port();
    ASSERT_NE(port, 0) << recv.output();
    const ProgramRun stream =
        run_skincap("stream --in " + quoted(tmp_ / "mesh") +
                    " --to 127.0.0.1:" + std::to_string(port) + " --rate 200 --max-payload 1200");
    EXPECT_EQ(stream.exit_code, 0) << stream.output;
    EXPECT_NE(stream.output.find("streamed 20 frames (0 dropped)"), std::string::npos)
        << stream.output;
    ASSERT_EQ(recv.wait(), 0) << recv.output();
    EXPECT_NE(recv.output().find("received 20 frames (20 complete"), std::string::npos)
        << recv.output();
    expect_same_frames(out, kFrames);

    const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    EXPECT_EQ(j["frames"]["written"], kFrames);
    EXPECT_EQ(j["frames"]["complete"], kFrames);
    EXPECT_EQ(j["frames"]["partial"], 0);
    EXPECT_EQ(j["frames"]["lost"], 0);
    EXPECT_EQ(j["ended_by"], "--frames");
    EXPECT_EQ(j["announce"]["box_name"], "skincap-stream");
    EXPECT_EQ(j["latency_ms"]["samples"], kFrames);
    EXPECT_TRUE(j["latency_ms"].contains("p50"));
    EXPECT_TRUE(j["latency_ms"].contains("p99"));
    EXPECT_GE(j["latency_ms"]["mean"].get<double>(), j["latency_ms"]["min"].get<double>());
    EXPECT_LE(j["latency_ms"]["mean"].get<double>(), j["latency_ms"]["max"].get<double>());
    EXPECT_GE(j["latency_ms"]["min"].get<double>(), 0.0) << "receive - capture - offset";
    EXPECT_GT(j["datagrams"]["received"].get<int>(), kFrames);
    EXPECT_EQ(j["datagrams"]["received"], j["datagrams"]["accepted"]);
    EXPECT_EQ(j["recording"]["records"], j["datagrams"]["received"]);
    EXPECT_GT(j["bytes"].get<int>(), 0);

    // The recording replays to byte-identical files (the same datagrams, the same capture times).
    const fs::path again = tmp_ / "replayed";
    const ProgramRun replay =
        run_skincap("recv --replay " + quoted(rec) + " --out " + quoted(again));
    ASSERT_EQ(replay.exit_code, 0) << replay.output;
    for (int i = 0; i < kFrames; ++i)
        EXPECT_EQ(slurp(again / frame_name(i)), slurp(out / frame_name(i))) << frame_name(i);
    const auto jr = nlohmann::json::parse(slurp(again / "summary.json"));
    EXPECT_EQ(jr["frames"]["complete"], kFrames);
    EXPECT_EQ(jr["replay"]["records"], j["recording"]["records"]);
    EXPECT_EQ(jr["replay"]["torn_tail_bytes"], 0);
}

TEST_F(RecvStream, SigtermEndsRecvWithItsSummary) {
    const fs::path out = tmp_ / "recv-term";
    Background recv(SKINCAP_BIN, "recv --listen 127.0.0.1:0 --out " + quoted(out));
    const int port = recv.port();
    ASSERT_NE(port, 0) << recv.output();
    const ProgramRun stream =
        run_skincap("stream --in " + quoted(tmp_ / "mesh") +
                    " --to 127.0.0.1:" + std::to_string(port) + " --rate 200 --frames 5");
    ASSERT_EQ(stream.exit_code, 0) << stream.output;
    recv.signal(SIGTERM);  // what was sent is in recv's socket buffer: it drains, then stops
    ASSERT_EQ(recv.wait(), 0) << recv.output();
    const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    EXPECT_EQ(j["ended_by"], "signal");
    EXPECT_EQ(j["frames"]["written"], 5);
    expect_same_frames(out, 5);
}

TEST_F(RecvStream, BadInputIsRefusedAndNamed) {
    ProgramRun r = run_skincap("recv --listen 127.0.0.1 --out " + quoted(tmp_ / "x1"));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find("'127.0.0.1'"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(tmp_ / "x1"));

    // A port in use.
    const int s = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t len = sizeof a;
    ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
    const std::string busy = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
    r = run_skincap("recv --listen " + busy + " --out " + quoted(tmp_ / "x2"));
    ::close(s);
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find(busy), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("in use"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(tmp_ / "x2"));

    r = run_skincap("stream --in " + quoted(tmp_ / "mesh") + " --to nowhere:5005");
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find("nowhere"), std::string::npos) << r.output;

    fs::create_directories(tmp_ / "empty");
    r = run_skincap("stream --in " + quoted(tmp_ / "empty") + " --to 127.0.0.1:9");
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find("no frame_NNNNNN.ply"), std::string::npos) << r.output;

    fs::create_directories(tmp_ / "broken");
    fs::copy_file(tmp_ / "mesh" / frame_name(0), tmp_ / "broken" / frame_name(0));
    std::ofstream(tmp_ / "broken" / frame_name(1)) << "ply\nformat nonsense\n";
    r = run_skincap("stream --in " + quoted(tmp_ / "broken") + " --to 127.0.0.1:9 --rate 1000");
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find(frame_name(1)), std::string::npos) << r.output;

    r = run_skincap("recv --replay " + quoted(tmp_ / "mesh" / frame_name(0)) + " --out " +
                    quoted(tmp_ / "x3"));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find("not a skincap stream recording"), std::string::npos) << r.output;
}

}  // namespace
