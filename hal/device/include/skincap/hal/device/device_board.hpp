// SPDX-License-Identifier: Apache-2.0
// The box's own devices as a Board: two IMX296 cameras through libcamera (hal/libcamera) in
// external trigger mode, and the trigger line through libgpiod (hal/gpiod): a master drives the
// pulse train, a slave timestamps another box's. Built only with both device libraries
// (SKINCAP_WITH_LIBCAMERA and SKINCAP_WITH_GPIOD).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "skincap/hal/board.hpp"

namespace skincap::hal::device {

struct DeviceBoardConfig {
    // A name starting with '/' is a libcamera id (a device-tree path); anything else a model, the
    // two cameras of one model told apart by their order of ids. right "" or equal to left: the
    // second camera of that model.
    std::string left, right;
    uint32_t width_px = 1456, height_px = 1088;
    uint32_t exposure_us = 4000;
    double gain = 1.0;
    uint32_t buffers = 12;
    int64_t frame_timeout_ns = 1'000'000'000;  // a silent camera is restarted (0: never)
    std::string chip = "gpiochip0";
    uint32_t line = 17;
    bool master = true;  // drive the line (else timestamp its falling edges)
    PulseTrain train;    // what start() drives (master)
    core::StereoCalibration calibration;
    core::FabricInfo fabric;
};

class DeviceBoard final : public Board {
  public:
    // Opens and configures both cameras, then the trigger line. Errors name the camera or line.
    static Result<std::unique_ptr<DeviceBoard>> open(const DeviceBoardConfig& config);
    ~DeviceBoard() override;

    StereoRig& cameras() override { return *rig_; }
    Trigger& trigger() override { return *trigger_; }
    Clock& clock() override { return clock_; }
    const core::StereoCalibration& calibration() const override { return config_.calibration; }
    const core::FabricInfo& fabric() const override { return config_.fabric; }
    Status start() override;
    Status stop() override;
    bool train_finished() override;

  private:
    explicit DeviceBoard(const DeviceBoardConfig& config) : config_(config) {}
    DeviceBoardConfig config_;
    SystemClock clock_;
    std::unique_ptr<StereoRig> rig_;
    std::unique_ptr<Trigger> trigger_;
};

}  // namespace skincap::hal::device
