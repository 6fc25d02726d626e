// skincapd end to end in simulation: the daemon (sim trigger and cameras on the wall clock, the
// real pairing, core and publisher) streams to `skincap recv` over loopback; systemd's notify
// protocol against a fake NOTIFY_SOCKET; SIGTERM; a restart that resumes from the state dir.
#include <signal.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "../core/temp_dir.hpp"
#include "../systemd/fake_notify_socket.hpp"
#include "../tools/run_skincap.hpp"
#include "skincap/core/take.hpp"

namespace {

namespace fs = std::filesystem;
using skincap::test::Background;
using skincap::test::quoted;

// Few prerendered frames: start-up renders them (about 0.1 s a pair here).
constexpr const char* kConfig = "sim: {prerender_frames: 24}\nhealth_period_ms: 500\n";

struct Rig {
    skincap::test::TempDir dir{"skincapd"};
    fs::path config = dir.path() / "skincapd.yml";
    fs::path state = dir.path() / "state";
    Rig() { std::ofstream(config) << kConfig; }
    std::string args(const std::string& extra) const {
        return "--config " + quoted(config) + " --state-dir " + quoted(state) + " " + extra;
    }
};

YAML::Node summary(const fs::path& p) {
    return YAML::LoadFile(p.string());
}

TEST(Skincapd, StreamsToRecvOnLoopbackWithNothingLost) {
    Rig rig;
    const fs::path out = rig.dir.path() / "recv", rec = rig.dir.path() / "takes";
    constexpr int kFrames = 150;
    Background recv(SKINCAP_BIN, "recv --listen 127.0.0.1:0 --out " + quoted(out) + " --frames " +
                                     std::to_string(kFrames) + " --seconds 120");
    const int port = recv.port();
    ASSERT_GT(port, 0) << recv.output();
    Background d(SKINCAPD_BIN, rig.args("--sim occlusion --frames " + std::to_string(kFrames) +
                                        " --stream 127.0.0.1:" + std::to_string(port) +
                                        " --summary " + quoted(rig.dir.path() / "sum.yml")));
    ASSERT_EQ(d.wait(120), 0) << d.output();
    ASSERT_EQ(recv.wait(60), 0) << recv.output() << d.output();
    const auto s = summary(rig.dir.path() / "sum.yml");
    EXPECT_EQ(s["triggers"].as<int>(), kFrames) << d.output();
    EXPECT_EQ(s["paired"].as<int>(), kFrames);
    EXPECT_EQ(s["tracked"].as<int>(), kFrames);
    EXPECT_EQ(s["published"].as<int>(), kFrames);
    EXPECT_EQ(s["camera_drops"].as<int>(), 0);
    EXPECT_EQ(s["unpaired"].as<int>(), 0);
    EXPECT_EQ(s["track_errors"].as<int>(), 0);
    EXPECT_GT(s["vertices"].as<int>(), 50);
    EXPECT_FALSE(s["rest_from_state"].as<bool>());
    // Accuracy of what was published against the simulator's ground truth.
    EXPECT_EQ(s["scored_frames"].as<int>(), kFrames);
    EXPECT_LE(s["state0_rmse_mm"].as<double>(), 0.3);
    EXPECT_GE(s["coverage"].as<double>(), 0.98);
    EXPECT_EQ(s["identity_errors"].as<int>(), 0);
    const auto j = nlohmann::json::parse(std::ifstream(out / "summary.json"));
    EXPECT_EQ(j["frames"]["complete"].get<int>(), kFrames) << j.dump();
    EXPECT_EQ(j["frames"]["lost"].get<int>(), 0) << j.dump();
    EXPECT_TRUE(fs::exists(rig.state / "rest_model.yml"));
    (void)rec;
}

// Recording the raw take while streaming: what the recorder cannot keep up with (PNG on a loaded
// 2-core machine) is dropped and counted, never a gap in the take or a stalled capture.
TEST(Skincapd, RecordsTheRawTakeWhileStreaming) {
    Rig rig;
    const fs::path rec = rig.dir.path() / "takes", sum = rig.dir.path() / "sum.yml";
    constexpr int kFrames = 60;
    Background d(SKINCAPD_BIN, rig.args("--sim occlusion --frames " + std::to_string(kFrames) +
                                        " --stream 127.0.0.1:9 --record " + quoted(rec) +
                                        " --summary " + quoted(sum)));
    ASSERT_EQ(d.wait(120), 0) << d.output();
    const auto s = summary(sum);
    EXPECT_EQ(s["paired"].as<int>(), kFrames);
    ASSERT_TRUE(fs::is_directory(rec));
    fs::path take;
    for (const auto& e : fs::directory_iterator(rec))
        take = e.path();
    auto reader = skincap::core::TakeReader::open(take);
    ASSERT_TRUE(reader.ok()) << reader.error().message;
    EXPECT_EQ((*reader)->frame_count(), size_t(s["recorded"].as<int>()));
    EXPECT_GT(s["recorded"].as<int>(), 0);
    // Every pair is accounted for: recorded, or dropped before the recorder or the core.
    EXPECT_EQ(s["recorded"].as<int>() + s["record_dropped"].as<int>() + s["core_drops"].as<int>(),
              kFrames)
        << d.output();
    EXPECT_EQ(s["record_errors"].as<int>(), 0);
    // Trigger sequence numbers only grow: a dropped pair is a jump, never a reordering.
    uint64_t last = 0;
    for (size_t i = 0; i < (*reader)->frame_count(); ++i) {
        auto f = (*reader)->read_frame(i);
        ASSERT_TRUE(f.ok()) << f.error().message;
        if (i > 0) {
            EXPECT_GT(f->meta.trigger_seq, last);
        }
        last = f->meta.trigger_seq;
    }
}

TEST(Skincapd, NotifiesSystemdAndStopsWithinASecondOfSigterm) {
    Rig rig;
    skincap::test::FakeNotifySocket sock;  // NOTIFY_SOCKET for the child
    ASSERT_TRUE(sock.error().empty()) << sock.error();
    Background d(SKINCAPD_BIN, rig.args("--sim rest --stream 127.0.0.1:9"));
    ASSERT_TRUE(sock.wait_for("READY=1", 60'000)) << d.output();
    // Health reaches STATUS= while running.
    bool status = false;
    for (int i = 0; i < 40 && !status; ++i) {
        auto m = sock.receive(100);
        status = m && m->find("STATUS=tracking") != std::string::npos;
    }
    EXPECT_TRUE(status) << d.output();
    const auto t0 = std::chrono::steady_clock::now();
    d.signal(SIGTERM);
    const int code = d.wait(10);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(code, 0) << d.output();
    EXPECT_LT(s, 1.0) << "stopping took " << s << " s";
    EXPECT_TRUE(sock.wait_for("STOPPING=1", 1000));
}

TEST(Skincapd, RestartResumesFromTheStateDirWithoutANewRestPose) {
    Rig rig;
    const fs::path sum = rig.dir.path() / "sum.yml";
    Background first(SKINCAPD_BIN, rig.args("--sim rest --frames 20 --stream 127.0.0.1:9"));
    ASSERT_EQ(first.wait(120), 0) << first.output();
    ASSERT_TRUE(fs::exists(rig.state / "rest_model.yml"));
    Background second(SKINCAPD_BIN, rig.args("--sim rest --frames 40 --stream 127.0.0.1:9 "
                                             "--summary " +
                                             quoted(sum)));
    ASSERT_EQ(second.wait(120), 0) << second.output();
    const auto s = summary(sum);
    EXPECT_TRUE(s["rest_from_state"].as<bool>());
    EXPECT_EQ(s["tracked"].as<int>(), 40);
    std::smatch m;
    const std::string log = second.output();
    ASSERT_TRUE(std::regex_search(log, m, std::regex("first mesh frame published ([0-9.]+) s")))
        << log;
    EXPECT_LE(std::stod(m[1]), 1.0) << log;
}

TEST(Skincapd, BadConfigurationExitsNamingTheKey) {
    Rig rig;
    std::ofstream(rig.config) << "stream: {destinaton: '127.0.0.1:9'}\n";  // misspelt
    Background d(SKINCAPD_BIN, rig.args(""));
    EXPECT_EQ(d.wait(30), 2);
    EXPECT_NE(d.output().find("stream.destinaton: unknown key"), std::string::npos) << d.output();
    std::ofstream(rig.config) << kConfig;
    Background bad(SKINCAPD_BIN, rig.args("--sim dance"));
    EXPECT_EQ(bad.wait(30), 2);
    EXPECT_NE(bad.output().find("unknown scenario 'dance'"), std::string::npos) << bad.output();
}

}  // namespace

namespace {

// backend: hardware on a machine without cameras (and without gpio chips): a clear error naming
// what was looked for, and a non-zero exit. The real capture paths need the box.
TEST(Skincapd, HardwareBackendWithoutCamerasSaysWhatIsMissing) {
    Rig rig;
    std::ofstream(rig.config) << "backend: hardware\n";
    Background nocal(SKINCAPD_BIN, rig.args(""));
    EXPECT_EQ(nocal.wait(30), 1);
    EXPECT_NE(nocal.output().find("cameras.calibration: needed by backend: hardware"),
              std::string::npos)
        << nocal.output();
    // A real calibration file: from a one-frame simulated take.
    const fs::path take = rig.dir.path() / "take";
    auto sim = skincap::test::run_skincap("sim --scenario rest --frames 1 --out " + quoted(take));
    ASSERT_EQ(sim.exit_code, 0) << sim.output;
    std::ofstream(rig.config) << "backend: hardware\ncameras: {left: imx296, calibration: '"
                              << (take / "calib.yml").string() << "'}\n";
    Background d(SKINCAPD_BIN, rig.args(""));
    const int code = d.wait(60);
    if (d.output().find("libcamera sees 0 cameras") == std::string::npos && code == 0)
        GTEST_SKIP() << "cameras present: " << d.output();
    EXPECT_EQ(code, 1) << d.output();
    EXPECT_NE(d.output().find("no camera with model 'imx296' found; libcamera sees 0 cameras"),
              std::string::npos)
        << d.output();
}

}  // namespace
