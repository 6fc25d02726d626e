// SPDX-License-Identifier: Apache-2.0
// The box's operator in process: skincapd's pipeline in simulation (sim trigger and cameras, the
// real pairing, core, publisher and recorder) driven through the Controller, as the control
// channel and the panel drive it: rest pose, takes, listing and fetching, refusals; the button
// and the status LED through the sim gpio lines.
#include "skincap/firmware/controller.hpp"

#include <time.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "../core/temp_dir.hpp"
#include "pipeline_stats.hpp"
#include "rest_capture.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/core/track/lattice.hpp"
#include "skincap/firmware/make_board.hpp"
#include "skincap/hal/panel/panel.hpp"
#include "skincap/hal/sim/gpio_lines.hpp"
#include "skincap/hal/sim/sim_board.hpp"

namespace skincap::firmware {
namespace {

namespace fs = std::filesystem;
using net::control::Reply;
using net::control::Request;
using nlohmann::json;

// As skincapd builds it: the board the configuration names, the snapshot's age taken before.
Result<std::unique_ptr<Pipeline>> make_pipeline(const DaemonConfig& cfg) {
    const auto started_at = fs::file_time_type::clock::now();
    auto board = make_board(cfg);
    if (!board)
        return board.error();
    return Pipeline::create(cfg, std::move(*board), started_at);
}

int64_t mono_ns() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Polls cond every 20 ms for up to limit_s: bounds a hang, assumes nothing of the machine's speed.
template <typename F>
bool eventually(F cond, double limit_s = 60) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
    while (std::chrono::steady_clock::now() < until) {
        if (cond())
            return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return cond();
}

class ControllerTest : public ::testing::Test {
  protected:
    void SetUp() override {
        cfg_.backend = Backend::sim;
        cfg_.sim.scenario = "occlusion";
        cfg_.sim.prerender_frames = 24;
        cfg_.rest.learn_at_start = false;  // as on set: the rest pose is asked for
        cfg_.state_dir = dir_.path() / "state";
        cfg_.record_dir = dir_.path() / "takes";
        cfg_.stream.destination = "127.0.0.1:9";  // discard: nobody listens
        auto p = make_pipeline(cfg_);
        ASSERT_TRUE(p.ok()) << p.error().message;
        pipeline_ = std::move(*p);
        ASSERT_TRUE(pipeline_->start().ok());
        ctl_ = std::make_unique<Controller>(*pipeline_, cfg_);
    }
    void TearDown() override {
        ctl_.reset();
        if (pipeline_) {
            EXPECT_TRUE(pipeline_->stop().ok());
        }
    }
    Reply call(const std::string& cmd, json args = json::object()) {
        Request r;
        r.command = cmd;
        r.args = std::move(args);
        Reply out = ctl_->handle(r);
        EXPECT_TRUE(out.body.contains("state")) << cmd << ": every reply carries the state";
        return out;
    }
    std::string mode() { return call("status").body["state"]["mode"]; }

    test::TempDir dir_{"skincap_controller"};
    DaemonConfig cfg_;
    std::unique_ptr<Pipeline> pipeline_;
    std::unique_ptr<Controller> ctl_;
};

TEST_F(ControllerTest, RestStartStopTakesFetch) {
    Reply r = call("status");
    ASSERT_TRUE(r.ok);
    EXPECT_EQ(r.body["state"]["mode"], "idle");
    EXPECT_TRUE(r.body["state"]["rest"].is_null());
    EXPECT_EQ(r.body["state"]["stream"], "127.0.0.1:9");
    // Tracking needs a rest pose: nothing is tracked before.
    ASSERT_TRUE(eventually([&] { return pipeline_->health().capture.paired >= 5; }));
    EXPECT_EQ(pipeline_->health().core.tracked, 0u);

    r = call("rest", {{"countdown_s", 0.2}});
    ASSERT_TRUE(r.ok) << r.error;
    const json& res = r.body["result"];
    EXPECT_GE(res["vertices"].get<int>(), 40);
    EXPECT_GE(res["rows"].get<int>(), 5);
    EXPECT_GE(res["cols"].get<int>(), 5);
    EXPECT_NEAR(res["mu_mm"].get<double>(), 20.0, 0.5);
    EXPECT_LT(res["sigma_mm"].get<double>(), 0.5);
    EXPECT_EQ(r.body["state"]["mode"], "tracking");
    EXPECT_TRUE(fs::exists(cfg_.state_dir / "rest_model.yml"));
    ASSERT_TRUE(eventually([&] { return pipeline_->health().core.tracked >= 5; }));
    EXPECT_TRUE(call("rest", {{"countdown_s", 31}}).error.find("countdown_s") != std::string::npos);

    r = call("start", {{"name", "t1"}});
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.body["state"]["mode"], "recording");
    EXPECT_EQ(r.body["state"]["take"], "t1");
    EXPECT_TRUE(call("start", {{"name", "t1"}}).ok);  // the same again: idempotent
    r = call("start", {{"name", "t2"}});
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("'t1' is running"), std::string::npos) << r.error;
    r = call("rest");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("stop it"), std::string::npos) << r.error;
    EXPECT_FALSE(call("files", {{"name", "t1"}}).ok);  // being recorded
    ASSERT_TRUE(eventually([&] { return pipeline_->health().record.recorded >= 5; }));

    r = call("stop");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.body["state"]["mode"], "tracking");
    EXPECT_TRUE(call("stop").ok);                      // nothing running: idempotent
    EXPECT_FALSE(call("start", {{"name", "t1"}}).ok);  // exists on the box

    r = call("takes");
    ASSERT_TRUE(r.ok);
    ASSERT_EQ(r.body["takes"].size(), 1u) << r.body.dump();
    const json& t = r.body["takes"][0];
    EXPECT_EQ(t["name"], "t1");
    EXPECT_TRUE(t["complete"].get<bool>());
    auto reader = core::TakeReader::open(cfg_.record_dir / "t1");
    ASSERT_TRUE(reader.ok()) << reader.error().message;
    EXPECT_EQ(t["frames"].get<size_t>(), (*reader)->frame_count());
    EXPECT_GE((*reader)->frame_count(), 5u);

    r = call("files", {{"name", "t1"}});
    ASSERT_TRUE(r.ok) << r.error;
    bool has_calib = false;
    for (const auto& f : r.body["files"])
        has_calib = has_calib || f["path"] == "calib.yml";
    EXPECT_TRUE(has_calib) << r.body.dump();
    std::ifstream in(cfg_.record_dir / "t1" / "calib.yml", std::ios::binary);
    const std::string want((std::istreambuf_iterator<char>(in)), {});
    std::string got;
    for (uint64_t off = 0;;) {
        r = call("fetch",
                 {{"name", "t1"}, {"file", "calib.yml"}, {"offset", off}, {"length", 100}});
        ASSERT_TRUE(r.ok) << r.error;
        got.append(r.data.begin(), r.data.end());
        off += r.data.size();
        if (r.body["eof"].get<bool>())
            break;
    }
    EXPECT_EQ(got, want);
    // Nothing outside a take's listed files, and no take name that is a path.
    EXPECT_FALSE(call("fetch", {{"name", "t1"}, {"file", "../state/rest_model.yml"}}).ok);
    EXPECT_FALSE(call("fetch", {{"name", "t1"}, {"file", "/etc/passwd"}}).ok);
    EXPECT_FALSE(call("fetch", {{"name", ".."}, {"file", "rest_model.yml"}}).ok);
    EXPECT_FALSE(call("files", {{"name", "nope"}}).ok);
    EXPECT_FALSE(call("fetch", {{"name", "t1"}, {"file", "calib.yml"}, {"offset", 1u << 30}}).ok);

    // A take that only streams; a destination change.
    r = call("start", {{"name", "live"}, {"record", false}});
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_FALSE(fs::exists(cfg_.record_dir / "live"));
    EXPECT_TRUE(call("stop").ok);
    EXPECT_TRUE(call("stream", {{"destination", "127.0.0.1:19"}}).ok);
    EXPECT_EQ(call("status").body["state"]["stream"], "127.0.0.1:19");
    EXPECT_FALSE(call("stream", {{"destination", "nowhere"}}).ok);
    EXPECT_FALSE(call("start", {{"name", "../evil"}}).ok);
    EXPECT_FALSE(call("frobnicate").ok);
    EXPECT_GE(ctl_->counters().refused, 10u);
}

TEST_F(ControllerTest, ButtonAndLedThroughTheSimLines) {
    auto in = std::make_unique<hal::sim::ScriptedInputLine>("sim-button");
    hal::sim::ScriptedInputLine* button_line = in.get();
    hal::panel::ButtonConfig bc;
    bc.long_press_ns = 600'000'000;
    auto button = hal::panel::Button::start(std::move(in), bc,
                                            [&](hal::panel::Press p) { ctl_->on_press(p); });
    ASSERT_TRUE(button.ok()) << button.error().message;
    auto out = std::make_unique<hal::sim::RecordingLine>(100000, "sim-led");
    hal::sim::RecordingLine* led_line = out.get();
    auto led = hal::panel::StatusLed::start(std::move(out));
    ASSERT_TRUE(led.ok());
    ctl_->set_led(led->get());
    ASSERT_TRUE(eventually([&] {
        ctl_->tick(mono_ns());
        return ctl_->led_pattern() == hal::panel::LedPattern::idle;
    }));
    // Active low: pressed pulls the line down. A 150 ms press is short: the rest pose. A finger
    // presses again only after it has let go: the next press starts 100 ms after the last release
    // (a press pushed before the last release's stamp would merge with it into one press).
    int64_t released_ns = 0;
    auto press = [&](int64_t hold_ns) {
        const int64_t wait_ns = released_ns + 100'000'000 - mono_ns();
        if (wait_ns > 0)
            std::this_thread::sleep_for(std::chrono::nanoseconds(wait_ns));
        const int64_t t = mono_ns();
        released_ns = t + hold_ns;
        button_line->push({t, false});
        button_line->push({released_ns, true});
    };
    press(150'000'000);
    ASSERT_TRUE(eventually([&] {
        ctl_->tick(mono_ns());
        return pipeline_->health().rest.vertices > 0 &&
               ctl_->led_pattern() == hal::panel::LedPattern::tracking;
    })) << call("status").body.dump();
    EXPECT_TRUE(eventually([&] { return led_line->level(); }));  // tracking: steady on
    // A long press starts a take, another stops it.
    press(900'000'000);
    ASSERT_TRUE(eventually([&] {
        ctl_->tick(mono_ns());
        return ctl_->led_pattern() == hal::panel::LedPattern::recording;
    })) << call("status").body.dump();
    const std::string take = call("status").body["state"]["take"];
    EXPECT_EQ(take.rfind("take-", 0), 0u) << take;
    ASSERT_TRUE(eventually([&] { return pipeline_->health().record.recorded >= 3; }));
    press(900'000'000);
    ASSERT_TRUE(eventually([&] {
        ctl_->tick(mono_ns());
        return ctl_->led_pattern() == hal::panel::LedPattern::tracking;
    }));
    EXPECT_TRUE(fs::is_directory(cfg_.record_dir / take));
    const auto c = ctl_->counters();
    EXPECT_EQ(c.short_presses, 1u);
    EXPECT_EQ(c.long_presses, 2u);
    EXPECT_EQ((*button)->counters().short_presses, 1u);
    // The recording pattern blinks: the recorded line has gone low and high again while it ran.
    size_t changes = 0;
    for (const auto& ch : led_line->changes())
        changes += 1, (void)ch;
    EXPECT_GE(changes, 3u);
    (*button)->stop();
    (*led)->stop();
    ctl_->set_led(nullptr);
    EXPECT_FALSE(led_line->level());
}

}  // namespace
}  // namespace skincap::firmware

namespace skincap::firmware {
namespace {

// A rest capture that sees no pair (the left camera stalled from the first trigger) fails at its
// deadline saying so, and the LED shows a fault.
TEST(ControllerFaults, RestCaptureWithoutFramesFailsAndSaysWhy) {
    test::TempDir dir("skincap_controller");
    DaemonConfig cfg;
    cfg.sim.prerender_frames = 4;
    cfg.sim.faults.stall_left_at = 0;
    cfg.sim.faults.stall_frames = 1'000'000;
    cfg.rest.learn_at_start = false;
    cfg.rest.attempt_ms = 300;
    cfg.state_dir = dir.path() / "state";
    cfg.stream.destination = "127.0.0.1:9";
    auto p = make_pipeline(cfg);
    ASSERT_TRUE(p.ok()) << p.error().message;
    ASSERT_TRUE((*p)->start().ok());
    Controller ctl(**p, cfg);
    net::control::Request r;
    r.command = "rest";
    const auto reply = ctl.handle(r);
    EXPECT_FALSE(reply.ok);
    EXPECT_EQ(reply.body["result"]["reason"], "no frames") << reply.body.dump();
    EXPECT_NE(reply.error.find("no frames"), std::string::npos) << reply.error;
    EXPECT_EQ(reply.body["state"]["mode"], "idle");
    ctl.tick(mono_ns());
    EXPECT_EQ(ctl.led_pattern(), hal::panel::LedPattern::fault);
    r.command = "start";
    r.args = {{"name", "x"}};
    const auto no_dir = ctl.handle(r);
    EXPECT_FALSE(no_dir.ok);
    EXPECT_NE(no_dir.error.find("record_dir"), std::string::npos) << no_dir.error;
    EXPECT_TRUE((*p)->stop().ok());
}

}  // namespace
}  // namespace skincap::firmware

namespace skincap::firmware {
namespace {

// A restart resumes the tracker's snapshot if it was young enough when the daemon started: the
// seconds the start-up takes (the sim renders its frames, cameras open) do not age it. The pause
// between create() and start() stands for a long start-up.
TEST(PipelineResume, SnapshotAgeIsItsAgeAtStart) {
    test::TempDir dir("skincap_pipeline");
    DaemonConfig cfg;
    cfg.sim.scenario = "occlusion";
    cfg.sim.prerender_frames = 24;
    cfg.state_dir = dir.path() / "state";
    cfg.stream.destination = "127.0.0.1:9";
    cfg.max_frames = 30;
    {
        auto p = make_pipeline(cfg);
        ASSERT_TRUE(p.ok()) << p.error().message;
        ASSERT_TRUE((*p)->start().ok());
        ASSERT_TRUE(eventually([&] { return (*p)->finished(); }));
        ASSERT_TRUE((*p)->stop().ok());
        EXPECT_GT((*p)->health().rest.state_saves, 0u);
    }
    const fs::path snap = cfg.state_dir / "tracker_state.yml";
    ASSERT_TRUE(fs::exists(snap));
    cfg.tracking_state.resume_max_age_s = 6;
    auto resumed = [&](std::chrono::seconds age) {
        fs::last_write_time(snap, fs::file_time_type::clock::now() - age);
        auto p = make_pipeline(cfg);
        EXPECT_TRUE(p.ok()) << p.error().message;
        if (!p.ok())
            return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(1500));
        EXPECT_TRUE((*p)->start().ok());
        EXPECT_TRUE(eventually([&] { return (*p)->tracking(); }));
        const Health h = (*p)->health();
        EXPECT_TRUE((*p)->stop().ok());
        EXPECT_TRUE(h.rest.from_state);
        return h.rest.tracking_from_state;
    };
    EXPECT_TRUE(resumed(std::chrono::seconds(5)));   // 5 s at start, 6.5 s once started
    EXPECT_FALSE(resumed(std::chrono::seconds(7)));  // too old: from the rest model
}

}  // namespace
}  // namespace skincap::firmware

namespace skincap::firmware {
namespace {

// A board built in the test: the sim board, its hooks counted. Every tracked mesh reaches
// on_published, and the board's score is the health's.
class CountingBoard final : public hal::Board {
  public:
    explicit CountingBoard(std::unique_ptr<hal::sim::SimBoard> sim) : sim_(std::move(sim)) {}
    hal::StereoRig& cameras() override { return sim_->cameras(); }
    hal::Trigger& trigger() override { return sim_->trigger(); }
    hal::Clock& clock() override { return sim_->clock(); }
    const core::StereoCalibration& calibration() const override { return sim_->calibration(); }
    const core::FabricInfo& fabric() const override { return sim_->fabric(); }
    Status start() override { return sim_->start(); }
    Status stop() override { return sim_->stop(); }
    bool train_finished() override { return sim_->train_finished(); }
    void on_published(const core::MeshFrame& mesh, uint64_t trigger_seq) override {
        ++published_;
        sim_->on_published(mesh, trigger_seq);
    }
    std::optional<hal::BoardScore> score() const override {
        hal::BoardScore s;
        s.frames = published_;
        s.coverage = 0.5;
        return s;
    }

  private:
    std::unique_ptr<hal::sim::SimBoard> sim_;
    std::atomic<uint64_t> published_{0};
};

TEST(PipelineBoard, RunsOnAnInjectedBoard) {
    test::TempDir dir("skincap_pipeline");
    DaemonConfig cfg;
    cfg.sim.prerender_frames = 12;
    cfg.state_dir = dir.path() / "state";
    cfg.stream.destination = "127.0.0.1:9";
    cfg.max_frames = 180;  // 3 s: the rest pose is learned from the first pairs, then tracked
    auto sc = sim_board_config(cfg);
    ASSERT_TRUE(sc.ok()) << sc.error().message;
    EXPECT_EQ(sc->pulses, 180u);
    EXPECT_EQ(sc->scenario, core::Scenario::occlusion);
    auto sim = hal::sim::SimBoard::create(*sc);
    ASSERT_TRUE(sim.ok()) << sim.error().message;
    auto p = Pipeline::create(cfg, std::make_unique<CountingBoard>(std::move(*sim)));
    ASSERT_TRUE(p.ok()) << p.error().message;
    ASSERT_TRUE((*p)->start().ok());
    ASSERT_TRUE(eventually([&] { return (*p)->finished(); }));
    ASSERT_TRUE((*p)->stop().ok());
    const Health h = (*p)->health();
    // The board's train in full: every slot driven or skipped (late on a loaded machine).
    EXPECT_EQ(h.capture.triggers + h.capture.trigger_missed, 180u);
    EXPECT_GT(h.core.tracked, 0u) << health_line(h);
    EXPECT_EQ(h.score.frames, h.core.tracked);  // the hook saw every mesh, health the score
    EXPECT_DOUBLE_EQ(h.score.coverage, 0.5);
    EXPECT_EQ(h.mode, Mode::stopped);
}

// The sim's scenarios are known where the board is made, not by the configuration's parser.
TEST(PipelineBoard, UnknownSimScenarioNamesTheKeyAndTheChoices) {
    DaemonConfig cfg;
    cfg.source = "box.yml";
    cfg.sim.scenario = "dance";
    auto sc = sim_board_config(cfg);
    ASSERT_FALSE(sc.ok());
    EXPECT_EQ(sc.error().message,
              "box.yml: sim.scenario: unknown scenario 'dance' (rest, bulge, occlusion, fast, "
              "flexion, stress, seam)");
}

TEST(PipelineBoard, NoBoardIsAnError) {
    DaemonConfig cfg;
    EXPECT_FALSE(Pipeline::create(cfg, nullptr).ok());
}

// The table's output, as the journal, STATUS= and the summary have always printed it.
TEST(HealthTable, LineAndSummaryKeys) {
    Health h;
    h.state = "recording";
    h.take = "t1";
    h.capture = {1, 2, 3, 4, 5, 6, 7, 8, 9};
    h.core.untracked = 10;
    h.core.tracked = 11;
    h.core.vertices = 12;
    h.core.track_ms_mean = 1.234;
    h.stream.published = 13;
    h.stream.publish_failures = 14;
    h.record = {15, 16, 17};
    h.core.latency_p50_ns = 1'500'000;
    h.core.latency_p99_ns = 2'250'000;
    h.core.latency_max_ns = 3'130'000;
    EXPECT_EQ(health_line(h),
              "recording t1: triggers 1 (missed 2), frames 3/4, camera drops 5, restarts 6, "
              "paired 7, unpaired 8, core drops 9, untracked 10, tracked 11 (12 vertices, 1.23 "
              "ms), published 13, send failures 14, recorded 15 (dropped 16), latency p50 1.50 ms "
              "p99 2.25 ms max 3.13 ms");
    h.take.clear();
    h.state = "idle";
    EXPECT_EQ(health_line(h).substr(0, 16), "idle: triggers 1");
    std::vector<std::string> keys;
    for (const auto& f : health_fields())
        keys.push_back(f.key);
    const std::vector<std::string> summary = {"triggers",
                                              "trigger_missed",
                                              "frames_left",
                                              "frames_right",
                                              "camera_drops",
                                              "camera_restarts",
                                              "paired",
                                              "unpaired",
                                              "core_drops",
                                              "untracked",
                                              "tracked",
                                              "track_errors",
                                              "published",
                                              "publish_failures",
                                              "unstreamed",
                                              "recorded",
                                              "record_dropped",
                                              "record_errors",
                                              "latency_p50_ms",
                                              "latency_p99_ms",
                                              "latency_max_ms",
                                              "latency_mean_ms",
                                              "trigger_to_capture_ms",
                                              "track_ms_mean",
                                              "rest_from_state",
                                              "tracking_from_state",
                                              "state_saves",
                                              "rest_vertices",
                                              "rest_attempts",
                                              "rest_failures",
                                              "vertices",
                                              "measured",
                                              "tracking_lost",
                                              "lost_episodes",
                                              "scored_frames",
                                              "state0_rmse_mm",
                                              "coverage",
                                              "identity_errors"};
    EXPECT_EQ(keys, summary);
}

// Core's kind of rest failure, not its text, picks the technician's words.
TEST(RestReason, FromCoresKind) {
    EXPECT_STREQ(rest_reason(core::RestFailure::no_fabric), "no fabric seen");
    EXPECT_STREQ(rest_reason(core::RestFailure::too_few_corners), "too few corners");
    EXPECT_STREQ(rest_reason(core::RestFailure::registration_ambiguous),
                 "stereo registration ambiguous");
    EXPECT_STREQ(rest_reason(core::RestFailure::registration_failed), "stereo registration failed");
    EXPECT_STREQ(rest_reason(core::RestFailure::unknown), "stereo registration failed");
    auto none = core::build_lattice(std::vector<core::LatticePoint>(3), {});
    ASSERT_FALSE(none.ok());
    EXPECT_STREQ(rest_reason(core::rest_failure(none.error())), "no fabric seen");
}

}  // namespace
}  // namespace skincap::firmware

namespace skincap::firmware {
namespace {

// Tracking lost (CoreHealth::lost): under a quarter of the lattice measured for 30 meshes in a
// row; found again as soon as a quarter is; each loss counted once.
TEST(PipelineHealth, TrackingLostAfterHalfASecondUnderAQuarterMeasured) {
    PipelineStats stats;
    const auto feed = [&](uint32_t measured, uint32_t frames) {
        for (uint32_t k = 0; k < frames; ++k) {
            PipelineStats::Tracked t;
            t.vertices = 100;
            t.measured = measured;
            stats.tracked(t);
        }
        Health h;
        stats.fill(h);
        return h.core;
    };
    EXPECT_FALSE(feed(100, 10).lost);
    CoreHealth c = feed(20, CoreHealth::kLostFrames - 1);
    EXPECT_FALSE(c.lost);
    EXPECT_EQ(c.measured, 20u);
    c = feed(20, 1);
    EXPECT_TRUE(c.lost);
    EXPECT_EQ(c.lost_episodes, 1u);
    EXPECT_TRUE(feed(0, 100).lost);
    EXPECT_EQ(feed(0, 1).lost_episodes, 1u);
    c = feed(25, 1);  // exactly a quarter: measured again
    EXPECT_FALSE(c.lost);
    EXPECT_EQ(c.lost_episodes, 1u);
    EXPECT_FALSE(feed(24, CoreHealth::kLostFrames - 1).lost);
    EXPECT_FALSE(feed(60, 1).lost);  // the run starts again
    EXPECT_FALSE(feed(24, CoreHealth::kLostFrames - 1).lost);
    c = feed(24, 1);
    EXPECT_TRUE(c.lost);
    EXPECT_EQ(c.lost_episodes, 2u);
    // Health's table shows it (skincap ctl status, skincapd --summary).
    Health h;
    stats.fill(h);
    bool shown = false;
    for (const auto& f : health_fields())
        if (std::string(f.key) == "tracking_lost")
            shown = f.in_status && std::get<bool>(f.get(h));
    EXPECT_TRUE(shown);
}

}  // namespace
}  // namespace skincap::firmware
