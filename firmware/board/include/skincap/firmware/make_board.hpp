// SPDX-License-Identifier: Apache-2.0
// The one place the daemon's devices are chosen: the configuration's backend becomes a hal::Board
// (hal/sim's SimBoard, or hal/device's DeviceBoard on a build with both device backends).
#pragma once

#include <memory>

#include "skincap/firmware/config.hpp"
#include "skincap/hal/board.hpp"
#include "skincap/hal/sim/sim_board.hpp"

namespace skincap::firmware {

// The sim section (with the trigger's rate, the cameras' exposure and buffers, max_frames) as the
// sim board's configuration. Errors: an unknown sim.scenario.
Result<hal::sim::SimBoardConfig> sim_board_config(const DaemonConfig& config);

// Builds the board config.backend names (sim: renders its frames now, logging progress). Errors
// name what is missing (a camera, the gpio chip, the calibration, the device backends).
Result<std::unique_ptr<hal::Board>> make_board(const DaemonConfig& config);

}  // namespace skincap::firmware
