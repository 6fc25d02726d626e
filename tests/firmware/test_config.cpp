// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/config.hpp"

#include <fstream>
#include <string>

#include <gtest/gtest.h>

namespace skincap::firmware {
namespace {

std::string error_of(const std::string& yaml) {
    auto c = parse_config(yaml, "t.yml");
    return c.ok() ? std::string("(parsed)") : c.error().message;
}

TEST(DaemonConfig, ShippedFileIsTheDefaults) {
    auto c = load_config(std::string(SKINCAP_SOURCE_DIR) + "/firmware/skincapd.yml");
    ASSERT_TRUE(c.ok()) << c.error().message;
    const DaemonConfig d;
    EXPECT_EQ(c->backend, d.backend);
    EXPECT_EQ(c->sim.scenario, d.sim.scenario);
    EXPECT_EQ(c->sim.prerender_frames, d.sim.prerender_frames);
    EXPECT_EQ(c->sim.readout_us, d.sim.readout_us);
    EXPECT_EQ(c->cameras.width_px, d.cameras.width_px);
    EXPECT_EQ(c->cameras.exposure_us, d.cameras.exposure_us);
    EXPECT_EQ(c->trigger.rate_hz, d.trigger.rate_hz);
    EXPECT_EQ(c->trigger.line, d.trigger.line);
    EXPECT_EQ(c->stream.destination, d.stream.destination);
    EXPECT_EQ(c->queues.pairs, d.queues.pairs);
    EXPECT_EQ(c->state_dir, d.state_dir);
    EXPECT_EQ(c->max_frames, d.max_frames);
    EXPECT_EQ(c->fabric_around_squares, d.fabric_around_squares);
}

TEST(DaemonConfig, ReadsEveryKind) {
    auto c = parse_config(
        "backend: hardware\nsim: {scenario: fast, seed: 9, prerender_frames: 30, readout_us: "
        "1500}\n"
        "cameras: {left: imx296, exposure_us: 2000, gain: 2.5}\n"
        "trigger: {role: slave, line: 4, rate_hz: 30}\n"
        "stream: {destination: '239.1.2.3:9000', box_name: box2}\nqueues: {pairs: 2}\n"
        "state_dir: /tmp/s\nrecord_dir: /tmp/r\nmax_frames: 100\nfabric_around_squares: 15\n",
        "t.yml");
    ASSERT_TRUE(c.ok()) << c.error().message;
    EXPECT_EQ(c->backend, Backend::hardware);
    EXPECT_EQ(c->sim.scenario, "fast");
    EXPECT_EQ(c->sim.seed, 9u);
    EXPECT_EQ(c->sim.prerender_frames, 30u);
    EXPECT_EQ(c->sim.readout_us, 1500u);
    EXPECT_EQ(c->cameras.left, "imx296");
    EXPECT_EQ(c->cameras.exposure_us, 2000u);
    EXPECT_DOUBLE_EQ(c->cameras.gain, 2.5);
    EXPECT_EQ(c->trigger.role, TriggerRole::slave);
    EXPECT_EQ(c->trigger.line, 4u);
    EXPECT_DOUBLE_EQ(c->trigger.rate_hz, 30);
    EXPECT_EQ(c->stream.destination, "239.1.2.3:9000");
    EXPECT_EQ(c->stream.box_name, "box2");
    EXPECT_EQ(c->queues.pairs, 2u);
    EXPECT_EQ(c->state_dir, "/tmp/s");
    EXPECT_EQ(c->record_dir, "/tmp/r");
    EXPECT_EQ(c->max_frames, 100u);
    EXPECT_EQ(c->fabric_around_squares, 15);
    EXPECT_TRUE(parse_config("", "empty.yml").ok());  // all defaults
}

TEST(DaemonConfig, RejectsUnknownKeysNamingThem) {
    EXPECT_NE(error_of("bakend: sim\n").find("t.yml: bakend: unknown key"), std::string::npos)
        << error_of("bakend: sim\n");
    EXPECT_NE(error_of("stream: {destinaton: 'a:1'}\n").find("stream.destinaton: unknown key"),
              std::string::npos);
    EXPECT_NE(error_of("trigger: {line: 3, line: 4}\n").find("trigger.line: given twice"),
              std::string::npos)
        << error_of("trigger: {line: 3, line: 4}\n");
}

TEST(DaemonConfig, RejectsBadValuesNamingTheKey) {
    const std::pair<const char*, const char*> cases[] = {
        {"backend: camera\n", "backend: must be sim or hardware"},
        {"trigger: {line: -1}\n", "trigger.line: must be in [0, 1023], got -1"},
        {"trigger: {rate_hz: fast}\n", "trigger.rate_hz: must be a number"},
        {"trigger: {rate_hz: 1000}\n", "trigger.rate_hz: must be in"},
        {"trigger: {role: boss}\n", "trigger.role: must be master or slave"},
        {"cameras: {buffers: 1}\n", "cameras.buffers: must be in [2, 32]"},
        {"cameras: {exposure_us: 20000}\n", "cameras.exposure_us: must be shorter than a trigger"},
        {"stream: {destination: 'localhost'}\n", "stream.destination: must be ADDR:PORT"},
        {"stream: {destination: 'a:99999'}\n", "stream.destination: port must be 1..65535"},
        {"stream: [1, 2]\n", "stream: must be a mapping"},
        {"state_dir: ''\n", "state_dir: must not be empty"},
        {"max_frames: [3]\n", "max_frames: must be an integer"},
        {"sim: {seed: 1.5}\n", "sim.seed: must be an integer"},
        {"sim: {readout_us: -1}\n", "sim.readout_us"},
        {"{{{\n", "t.yml: not valid YAML"},
        {"queues: {pairs: 12}\n", "queues.pairs: must be below cameras.buffers (12)"},
        {"fabric_around_squares: 2\n", "fabric_around_squares: must be 0 (an open fabric) or at"},
        {"fabric_around_squares: -4\n", "fabric_around_squares: must be in [0, 32767]"},
    };
    for (const auto& [yaml, want] : cases)
        EXPECT_NE(error_of(yaml).find(want), std::string::npos) << yaml << " -> " << error_of(yaml);
}

TEST(DaemonConfig, MissingFileIsNamed) {
    auto c = load_config("/nonexistent/skincapd.yml");
    ASSERT_FALSE(c.ok());
    EXPECT_NE(c.error().message.find("/nonexistent/skincapd.yml"), std::string::npos);
}

}  // namespace
}  // namespace skincap::firmware
