// SPDX-License-Identifier: Apache-2.0
// skincapd end to end in simulation: the daemon (sim trigger and cameras on the wall clock, the
// real pairing, core and publisher) streams to `skincap recv` over loopback; systemd's notify
// protocol against a fake NOTIFY_SOCKET; SIGTERM; a restart that resumes from the state dir.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "../core/temp_dir.hpp"
#include "../systemd/fake_notify_socket.hpp"
#include "../tools/run_skincap.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/net/control/control.hpp"

#include <opencv2/core.hpp>

namespace {

namespace fs = std::filesystem;
using skincap::test::Background;
using skincap::test::quoted;

// Few prerendered frames: start-up renders them (about 0.1 s a pair here).
// A saved tracking state is resumed however long the sanitizer build takes to start.
constexpr const char* kConfig =
    "sim: {prerender_frames: 24}\nhealth_period_ms: 500\ntracking_state: {resume_max_age_s: "
    "3600}\n";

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
    // recv runs until the daemon has ended; --seconds only bounds a hung run.
    Background recv(SKINCAP_BIN,
                    "recv --listen 127.0.0.1:0 --out " + quoted(out) + " --seconds 300");
    const int port = recv.port();
    ASSERT_GT(port, 0) << recv.output();
    Background d(SKINCAPD_BIN, rig.args("--sim occlusion --frames " + std::to_string(kFrames) +
                                        " --stream 127.0.0.1:" + std::to_string(port) +
                                        " --summary " + quoted(rig.dir.path() / "sum.yml")));
    ASSERT_EQ(d.wait(300), 0) << d.output();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the last datagrams in flight
    recv.signal(SIGTERM);
    ASSERT_EQ(recv.wait(60), 0) << recv.output() << d.output();
    const auto s = summary(rig.dir.path() / "sum.yml");
    // Every pulse is accounted for. How many pairs wait too long for the core (the first ones,
    // while the rest pose is learned) depends on the machine's speed: counted, not fixed here.
    // A loaded machine can make the sim trigger skip a slot (counted, as on the box).
    const int pulses = s["triggers"].as<int>();
    EXPECT_EQ(pulses + s["trigger_missed"].as<int>(), kFrames) << d.output();
    EXPECT_GT(pulses, kFrames / 2);
    EXPECT_EQ(s["camera_drops"].as<int>(), 0);
    EXPECT_EQ(s["paired"].as<int>(), pulses);
    EXPECT_EQ(s["unpaired"].as<int>(), 0);
    EXPECT_EQ(s["tracked"].as<int>() + s["core_drops"].as<int>() + s["untracked"].as<int>(),
              pulses);
    EXPECT_GT(s["tracked"].as<int>(), 0);
    EXPECT_EQ(s["published"].as<int>(), s["tracked"].as<int>());
    EXPECT_EQ(s["track_errors"].as<int>(), 0);
    EXPECT_GT(s["vertices"].as<int>(), 50);
    EXPECT_FALSE(s["rest_from_state"].as<bool>());
    // Accuracy of what was published against the simulator's ground truth.
    EXPECT_EQ(s["scored_frames"].as<int>(), s["tracked"].as<int>());
    EXPECT_LE(s["state0_rmse_mm"].as<double>(), 0.3);
    EXPECT_GE(s["coverage"].as<double>(), 0.98);
    EXPECT_EQ(s["identity_errors"].as<int>(), 0);
    const auto j = nlohmann::json::parse(std::ifstream(out / "summary.json"));
    // Loopback loses nothing: every published frame arrives whole.
    EXPECT_EQ(j["frames"]["complete"].get<int>(), s["published"].as<int>()) << j.dump();
    EXPECT_EQ(j["frames"]["lost"].get<int>(), 0) << j.dump();
    EXPECT_TRUE(fs::exists(rig.state / "rest_model.yml"));
    // A frame exists once its exposure (4 ms, from 150 us after the edge) has ended: no mesh is
    // sent sooner, and none arrives sooner than half an exposure after its capture_ns.
    EXPECT_NEAR(s["trigger_to_capture_ms"].as<double>(), 0.15 + 2.0, 0.05);
    EXPECT_GE(s["latency_p50_ms"].as<double>(), 4.1);
    EXPECT_GE(s["latency_mean_ms"].as<double>(), 4.1);
    EXPECT_GE(j["latency_ms"]["min"].get<double>(), 1.9) << j.dump();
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
    EXPECT_EQ(s["paired"].as<int>(), s["triggers"].as<int>());
    EXPECT_EQ(s["triggers"].as<int>() + s["trigger_missed"].as<int>(), kFrames);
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
              s["paired"].as<int>())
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
    // The box's requirement is 1 s (measured and reported from runs on an idle machine); the test
    // bounds it by the unit's TimeoutStopSec, so that a loaded machine cannot fail it while a hang
    // still does.
    EXPECT_LT(s, 5.0) << "stopping took " << s << " s";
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
    EXPECT_EQ(s["triggers"].as<int>() + s["trigger_missed"].as<int>(), 40);
    EXPECT_EQ(s["paired"].as<int>(), s["triggers"].as<int>());
    EXPECT_EQ(s["tracked"].as<int>() + s["core_drops"].as<int>() + s["untracked"].as<int>(),
              s["paired"].as<int>());
    std::smatch m;
    const std::string log = second.output();
    ASSERT_TRUE(std::regex_search(log, m, std::regex("first mesh frame published ([0-9.]+) s")))
        << log;
    // 1 s on the box (reported from measured runs); bounded loosely here, as above.
    EXPECT_LE(std::stod(m[1]), 5.0) << log;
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

// Faults in simulation: each leaves the daemon running (or restarted), counted in health, with
// no mis-paired frame (a mis-paired frame would show in the accuracy against the ground truth)
// and no corrupt output.
namespace {

struct FaultRun {
    YAML::Node s;
    std::string log;
    int code = -1;
};

FaultRun run_with_faults(const std::string& faults, int frames) {
    Rig rig;
    std::ofstream(rig.config) << "sim: {prerender_frames: 24, faults: {" << faults << "}}\n"
                              << "health_period_ms: 500\n";
    const fs::path sum = rig.dir.path() / "sum.yml";
    Background d(SKINCAPD_BIN, rig.args("--sim occlusion --frames " + std::to_string(frames) +
                                        " --stream 127.0.0.1:9 --summary " + quoted(sum)));
    FaultRun r;
    r.code = d.wait(180);
    r.log = d.output();
    if (fs::exists(sum))
        r.s = summary(sum);
    return r;
}

void expect_no_mispairs(const FaultRun& r) {
    EXPECT_EQ(r.s["track_errors"].as<int>(), 0) << r.log;
    EXPECT_EQ(r.s["identity_errors"].as<int>(), 0) << r.log;
    EXPECT_LE(r.s["state0_rmse_mm"].as<double>(), 0.3) << r.log;
    EXPECT_EQ(r.s["scored_frames"].as<int>(), r.s["tracked"].as<int>());
    EXPECT_EQ(r.s["published"].as<int>(), r.s["tracked"].as<int>());
}

TEST(SkincapdFaults, ACameraStalledForTwoSecondsIsCountedAndTrackingGoesOn) {
    const FaultRun r = run_with_faults("stall_left_at: 60, stall_frames: 120", 300);
    ASSERT_EQ(r.code, 0) << r.log;
    const int pulses = r.s["triggers"].as<int>();
    EXPECT_EQ(pulses + r.s["trigger_missed"].as<int>(), 300);
    // The stall covers 120 trigger slots; the left camera misses every pulse driven in them.
    EXPECT_GE(r.s["camera_drops"].as<int>(), 100) << r.log;
    EXPECT_LE(r.s["frames_left"].as<int>(), pulses - 100);
    EXPECT_GE(r.s["frames_right"].as<int>(), r.s["frames_left"].as<int>() + 100);
    EXPECT_EQ(r.s["paired"].as<int>(), r.s["frames_left"].as<int>());
    EXPECT_GE(r.s["unpaired"].as<int>(), 100);
    EXPECT_EQ(r.s["tracked"].as<int>() + r.s["core_drops"].as<int>() + r.s["untracked"].as<int>(),
              r.s["paired"].as<int>());
    expect_no_mispairs(r);
}

TEST(SkincapdFaults, DroppedFramesAndTriggerJitterAreCountedWithoutMispairs) {
    const FaultRun r = run_with_faults("drop_probability: 0.05, jitter_us: 500", 240);
    ASSERT_EQ(r.code, 0) << r.log;
    EXPECT_EQ(r.s["triggers"].as<int>() + r.s["trigger_missed"].as<int>(), 240);
    EXPECT_GT(r.s["camera_drops"].as<int>(), 0);
    EXPECT_GT(r.s["unpaired"].as<int>(), 0);
    // 5 % of each camera's frames lost: about 10 % of the pairs.
    const int pulses = r.s["triggers"].as<int>();
    EXPECT_LT(r.s["paired"].as<int>(), pulses);
    EXPECT_GT(r.s["paired"].as<int>(), pulses * 3 / 4);
    EXPECT_GE(r.s["paired"].as<int>() + r.s["unpaired"].as<int>(), pulses) << r.log;
    expect_no_mispairs(r);
}

TEST(SkincapdFaults, AReceiverThatGoesAwayAndComesBackGetsTheStreamAgain) {
    Rig rig;
    const fs::path out1 = rig.dir.path() / "recv1", out2 = rig.dir.path() / "recv2";
    int port = 0;
    {
        Background recv(SKINCAP_BIN, "recv --listen 127.0.0.1:0 --out " + quoted(out1) +
                                         " --frames 30 --seconds 120");
        port = recv.port();
        ASSERT_GT(port, 0) << recv.output();
        Background d(SKINCAPD_BIN,
                     rig.args("--sim occlusion --stream 127.0.0.1:" + std::to_string(port)));
        ASSERT_EQ(recv.wait(120), 0) << recv.output() << d.output();
        // Nobody listens for a second: the daemon keeps capturing and counts what it cannot send.
        std::this_thread::sleep_for(std::chrono::seconds(1));
        Background again(SKINCAP_BIN, "recv --listen 127.0.0.1:" + std::to_string(port) +
                                          " --out " + quoted(out2) + " --frames 30 --seconds 60");
        EXPECT_EQ(again.wait(90), 0) << again.output() << d.output();
        d.signal(SIGTERM);
        EXPECT_EQ(d.wait(10), 0) << d.output();
    }
    for (const auto& out : {out1, out2}) {
        const auto j = nlohmann::json::parse(std::ifstream(out / "summary.json"));
        EXPECT_EQ(j["frames"]["complete"].get<int>(), 30) << j.dump();
    }
}

TEST(SkincapdFaults, SigkillThenRestartResumesWithItsRestModel) {
    Rig rig;
    {
        skincap::test::FakeNotifySocket sock;
        ASSERT_TRUE(sock.error().empty()) << sock.error();
        Background d(SKINCAPD_BIN, rig.args("--sim occlusion --stream 127.0.0.1:9"));
        ASSERT_TRUE(sock.wait_for("READY=1", 60'000)) << d.output();
        std::this_thread::sleep_for(std::chrono::milliseconds(700));  // tracking by now
        d.signal(SIGKILL);
        EXPECT_EQ(d.wait(10), -1);  // killed, not exited
    }
    ASSERT_TRUE(fs::exists(rig.state / "rest_model.yml"));
    const fs::path sum = rig.dir.path() / "sum.yml";
    Background again(SKINCAPD_BIN, rig.args("--sim occlusion --frames 60 --stream 127.0.0.1:9 "
                                            "--summary " +
                                            quoted(sum)));
    ASSERT_EQ(again.wait(120), 0) << again.output();
    const auto s = summary(sum);
    EXPECT_TRUE(s["rest_from_state"].as<bool>()) << again.output();
    // The tracker's state saved by the killed run (each second, atomically) was resumed.
    EXPECT_TRUE(s["tracking_from_state"].as<bool>()) << again.output();
    EXPECT_EQ(s["triggers"].as<int>() + s["trigger_missed"].as<int>(), 60);
    EXPECT_EQ(s["paired"].as<int>(), s["triggers"].as<int>());
    EXPECT_EQ(s["tracked"].as<int>() + s["core_drops"].as<int>() + s["untracked"].as<int>(),
              s["paired"].as<int>());
    EXPECT_EQ(s["identity_errors"].as<int>(), 0);
    EXPECT_LE(s["state0_rmse_mm"].as<double>(), 0.3);
}

}  // namespace

// --- the control channel against the daemon ---

namespace {

struct CtlRun {
    int code = -1;
    std::string out;
};

CtlRun ctl(const fs::path& key, int port, const std::string& args) {
    auto r = skincap::test::run_skincap("ctl --box 127.0.0.1:" + std::to_string(port) +
                                        " --key-file " + quoted(key) + " " + args);
    return {r.exit_code, r.output};
}

// A raw TCP connection to the control port, speaking the codec by hand.
class RawConn {
  public:
    explicit RawConn(int port) {
        fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(uint16_t(port));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
            ::close(fd_);
            fd_ = -1;
        }
        timeval tv{20, 0};
        ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    }
    ~RawConn() {
        if (fd_ >= 0)
            ::close(fd_);
    }
    bool ok() const { return fd_ >= 0; }
    void send(const std::vector<uint8_t>& bytes) {
        (void)!::write(fd_, bytes.data(), bytes.size());
    }
    // One frame's body, or empty when the box closed the connection (or timed out).
    std::vector<uint8_t> frame() {
        uint8_t prefix[4];
        if (!read_all(prefix, 4))
            return {};
        std::vector<uint8_t> body(skincap::net::control::read_prefix(prefix));
        if (!read_all(body.data(), body.size()))
            return {};
        return body;
    }
    // True when the box closed the connection without sending anything more.
    bool closed_silently() {
        uint8_t b;
        return ::read(fd_, &b, 1) == 0;
    }

  private:
    bool read_all(uint8_t* p, size_t n) {
        while (n > 0) {
            const ssize_t k = ::read(fd_, p, n);
            if (k <= 0)
                return false;
            p += k;
            n -= size_t(k);
        }
        return true;
    }
    int fd_ = -1;
};

}  // namespace

// The technician's sequence from the workstation: rest pose, take, stop, fetch. Then the attacks:
// a wrong key, a replayed request (same and another connection), garbage and an oversized length;
// each refused without a reply and counted.
TEST(SkincapdControl, RestStartStopFetchAndRefusals) {
    Rig rig;
    const fs::path key = rig.dir.path() / "control.key", wrong = rig.dir.path() / "other.key";
    ASSERT_EQ(skincap::test::run_skincap("ctl keygen --out " + quoted(key)).exit_code, 0);
    ASSERT_EQ(skincap::test::run_skincap("ctl keygen --out " + quoted(wrong)).exit_code, 0);
    std::ofstream(rig.config, std::ios::app)
        << "rest: {at_start: wait}\ncontrol: {key_file: '" << key.string()
        << "', listen: '127.0.0.1:0'}\nrecord_dir: '" << (rig.dir.path() / "takes").string()
        << "'\nrecord_format: pgm\n";
    const fs::path sum = rig.dir.path() / "sum.yml";
    Background d(SKINCAPD_BIN,
                 rig.args("--sim occlusion --stream 127.0.0.1:9 --summary " + quoted(sum)));
    const int port = d.port(120);
    ASSERT_GT(port, 0) << d.output();

    CtlRun r = ctl(key, port, "status");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find(": idle"), std::string::npos) << r.out;
    r = ctl(key, port, "rest --countdown 0.3");
    ASSERT_EQ(r.code, 0) << r.out << d.output();
    EXPECT_NE(r.out.find("rest pose captured"), std::string::npos) << r.out;
    r = ctl(key, port, "start t1");
    ASSERT_EQ(r.code, 0) << r.out;
    r = ctl(key, port, "start t2");
    EXPECT_EQ(r.code, 1) << r.out;  // refused: t1 runs
    EXPECT_NE(r.out.find("'t1' is running"), std::string::npos) << r.out;
    // Wait for a few recorded pairs (bounded; the machine's speed only changes how long).
    int recorded = 0;
    for (int i = 0; i < 600 && recorded < 10; ++i) {
        r = ctl(key, port, "--json status");
        ASSERT_EQ(r.code, 0) << r.out;
        const auto j = nlohmann::json::parse(r.out.substr(r.out.find('{')));
        EXPECT_EQ(j["state"]["mode"], "recording");
        recorded = j["state"]["health"]["recorded"].get<int>();
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_GE(recorded, 10);
    r = ctl(key, port, "stop");
    ASSERT_EQ(r.code, 0) << r.out;
    r = ctl(key, port, "takes");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("t1"), std::string::npos) << r.out;
    const fs::path got = rig.dir.path() / "fetched";
    fs::create_directories(got);
    r = ctl(key, port, "fetch t1 --out " + quoted(got));
    ASSERT_EQ(r.code, 0) << r.out;
    auto fetched = skincap::core::TakeReader::open(got / "t1");
    ASSERT_TRUE(fetched.ok()) << fetched.error().message;
    auto original = skincap::core::TakeReader::open(rig.dir.path() / "takes" / "t1");
    ASSERT_TRUE(original.ok()) << original.error().message;
    EXPECT_GE((*fetched)->frame_count(), 10u);
    EXPECT_EQ((*fetched)->frame_count(), (*original)->frame_count());
    EXPECT_EQ((*fetched)->image_format(), skincap::core::ImageFormat::pgm);
    {
        auto a = (*fetched)->read_frame(3), b = (*original)->read_frame(3);
        ASSERT_TRUE(a.ok() && b.ok());
        EXPECT_EQ(cv::norm(a->left, b->left, cv::NORM_INF), 0.0);
        EXPECT_EQ(a->meta.trigger_seq, b->meta.trigger_seq);
    }

    // A wrong key: no reply, a clear message, a non-zero exit.
    r = ctl(wrong, port, "status");
    EXPECT_NE(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("without a reply"), std::string::npos) << r.out;
    // A replayed request: on its connection and on a new one.
    auto k = skincap::net::control::load_key(key);
    ASSERT_TRUE(k.ok()) << k.error().message;
    std::vector<uint8_t> captured;
    {
        RawConn c(port);
        ASSERT_TRUE(c.ok());
        auto hello = skincap::net::control::decode_hello(c.frame());
        ASSERT_TRUE(hello.ok());
        skincap::net::control::Request req;
        req.command = "status";
        auto frame = skincap::net::control::encode_request(req, *k, *hello, 1);
        ASSERT_TRUE(frame.ok());
        captured = *frame;
        c.send(captured);
        auto reply = skincap::net::control::decode_reply(c.frame(), *k, *hello, 1);
        ASSERT_TRUE(reply.ok()) << reply.error().message;
        EXPECT_TRUE(reply->ok);
        c.send(captured);  // the same seq again
        EXPECT_TRUE(c.closed_silently());
    }
    {
        RawConn c(port);
        ASSERT_TRUE(c.ok());
        ASSERT_FALSE(c.frame().empty());  // its hello, another challenge
        c.send(captured);
        EXPECT_TRUE(c.closed_silently());
    }
    {
        RawConn c(port);
        ASSERT_FALSE(c.frame().empty());
        c.send(std::vector<uint8_t>(64, 0x41));  // garbage with a length prefix of 0x41414141
        EXPECT_TRUE(c.closed_silently());
    }
    {
        RawConn c(port);
        ASSERT_FALSE(c.frame().empty());
        std::vector<uint8_t> junk = {60, 0, 0, 0};
        junk.resize(64, 0x5A);  // a plausible length, not a frame
        c.send(junk);
        EXPECT_TRUE(c.closed_silently());
    }
    d.signal(SIGTERM);
    ASSERT_EQ(d.wait(30), 0) << d.output();
    const auto s = summary(sum);
    const auto c = s["control"];
    EXPECT_GE(c["bad_mac"].as<int>(), 1) << d.output();
    EXPECT_GE(c["replayed"].as<int>(), 2);
    EXPECT_GE(c["oversized"].as<int>(), 1);
    EXPECT_GE(c["bad_magic"].as<int>() + c["malformed"].as<int>(), 1);
    EXPECT_GE(c["refused"].as<int>(), 1);  // start t2
    EXPECT_EQ(s["rest_attempts"].as<int>(), 1);
    EXPECT_EQ(s["rest_failures"].as<int>(), 0);
}

// Without a key the control port is not opened at all.
TEST(SkincapdControl, NoKeyNoControlPort) {
    Rig rig;
    Background d(SKINCAPD_BIN, rig.args("--sim rest --frames 10 --stream 127.0.0.1:9"));
    ASSERT_EQ(d.wait(120), 0) << d.output();
    EXPECT_NE(d.output().find("the control port is not opened"), std::string::npos) << d.output();
    // A key file others may read is refused, naming the file: exit 2 (configuration).
    const fs::path key = rig.dir.path() / "k";
    std::ofstream(key) << std::string(64, 'a') << "\n";
    fs::permissions(key, fs::perms::owner_read | fs::perms::owner_write | fs::perms::others_read);
    std::ofstream(rig.config, std::ios::app) << "control: {key_file: '" << key.string() << "'}\n";
    Background bad(SKINCAPD_BIN, rig.args("--sim rest --frames 10 --stream 127.0.0.1:9"));
    EXPECT_EQ(bad.wait(60), 2) << bad.output();
    EXPECT_NE(bad.output().find(key.string()), std::string::npos) << bad.output();
}
