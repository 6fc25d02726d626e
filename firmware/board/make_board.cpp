// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/make_board.hpp"

#include <spdlog/spdlog.h>

#include "skincap/core/sim/scene.hpp"
#if SKINCAP_HAVE_DEVICES
#include "skincap/core/io/calibration_file.hpp"
#include "skincap/hal/device/device_board.hpp"
#endif

namespace skincap::firmware {
namespace {

Result<std::unique_ptr<hal::Board>> make_sim_board(const DaemonConfig& cfg) {
    auto sc = sim_board_config(cfg);
    if (!sc)
        return sc.error();
    auto b =
        hal::sim::SimBoard::create(*sc, [](const std::string& line) { spdlog::info("{}", line); });
    if (!b)
        return b.error();
    return std::unique_ptr<hal::Board>(std::move(*b));
}

Result<std::unique_ptr<hal::Board>> make_device_board(const DaemonConfig& cfg) {
#if SKINCAP_HAVE_DEVICES
    if (cfg.cameras.calibration.empty())
        return make_error(
            Errc::invalid_argument,
            cfg.source.string() + ": cameras.calibration: needed by backend: hardware");
    auto c = core::read_calibration(cfg.cameras.calibration);
    if (!c)
        return make_error(c.error().code, "cameras.calibration: " + c.error().message);
    hal::device::DeviceBoardConfig dc;
    dc.left = cfg.cameras.left;
    dc.right = cfg.cameras.right;
    dc.width_px = cfg.cameras.width_px;
    dc.height_px = cfg.cameras.height_px;
    dc.exposure_us = cfg.cameras.exposure_us;
    dc.gain = cfg.cameras.gain;
    dc.buffers = cfg.cameras.buffers;
    dc.frame_timeout_ns = int64_t(cfg.cameras.timeout_ms) * 1'000'000;
    dc.chip = cfg.trigger.chip;
    dc.line = cfg.trigger.line;
    dc.master = cfg.trigger.role == TriggerRole::master;
    dc.train = hal::PulseTrain{cfg.trigger.rate_hz, cfg.cameras.exposure_us, cfg.max_frames};
    dc.calibration = *c;
    dc.fabric.square_mm = cfg.fabric_square_mm;
    dc.fabric.around_squares = cfg.fabric_around_squares;
    auto b = hal::device::DeviceBoard::open(dc);
    if (!b)
        return b.error();
    return std::unique_ptr<hal::Board>(std::move(*b));
#else
    return make_error(Errc::not_supported,
                      cfg.source.string() +
                          ": backend: hardware: this skincapd was built without the libcamera and "
                          "gpiod backends (SKINCAP_WITH_LIBCAMERA, SKINCAP_WITH_GPIOD)");
#endif
}

}  // namespace

Result<hal::sim::SimBoardConfig> sim_board_config(const DaemonConfig& cfg) {
    const auto scenario = core::scenario_from_name(cfg.sim.scenario);
    if (!scenario) {
        std::string names;
        for (const std::string& n : core::scenario_names())
            names += (names.empty() ? "" : ", ") + n;
        return make_error(Errc::invalid_argument, cfg.source.string() +
                                                      ": sim.scenario: unknown scenario '" +
                                                      cfg.sim.scenario + "' (" + names + ")");
    }
    hal::sim::SimBoardConfig c;
    c.scenario = *scenario;
    c.seed = cfg.sim.seed;
    c.square_mm = cfg.sim.square_mm;
    c.rate_hz = cfg.trigger.rate_hz;
    c.exposure_us = cfg.cameras.exposure_us;
    c.buffers = cfg.cameras.buffers;
    c.pulses = cfg.max_frames;
    c.readout_ns = int64_t(cfg.sim.readout_us) * 1000;
    c.prerender_frames = cfg.sim.prerender_frames;
    c.faults.drop_probability = cfg.sim.faults.drop_probability;
    c.faults.stall_left_at = cfg.sim.faults.stall_left_at;
    c.faults.stall_frames = cfg.sim.faults.stall_frames;
    c.faults.jitter_us = cfg.sim.faults.jitter_us;
    return c;
}

Result<std::unique_ptr<hal::Board>> make_board(const DaemonConfig& config) {
    return config.backend == Backend::sim ? make_sim_board(config) : make_device_board(config);
}

}  // namespace skincap::firmware
