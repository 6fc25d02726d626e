// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/device/device_board.hpp"

#include "skincap/hal/gpiod/gpiod_trigger.hpp"
#include "skincap/hal/libcamera/libcamera_camera.hpp"

namespace skincap::hal::device {
namespace {

libcamera::CameraSelector selector(const std::string& name, uint32_t index) {
    libcamera::CameraSelector sel;
    if (!name.empty() && name[0] == '/')
        sel.id = name;
    else if (!name.empty())
        sel.model = name;
    sel.index = index;
    return sel;
}

}  // namespace

DeviceBoard::~DeviceBoard() = default;

Result<std::unique_ptr<DeviceBoard>> DeviceBoard::open(const DeviceBoardConfig& config) {
    std::unique_ptr<DeviceBoard> b(new DeviceBoard(config));
    auto session = libcamera::LibcameraSession::start();
    if (!session)
        return session.error();
    libcamera::LibcameraCameraConfig lc, rc;
    lc.name = "left";
    rc.name = "right";
    lc.select = selector(config.left, 0);
    rc.select = selector(config.right, config.right == config.left || config.right.empty() ? 1 : 0);
    lc.frame_timeout_ns = rc.frame_timeout_ns = config.frame_timeout_ns;
    auto left = libcamera::LibcameraCamera::open(*session, lc);
    if (!left)
        return left.error();
    auto right = libcamera::LibcameraCamera::open(*session, rc);
    if (!right)
        return right.error();
    auto r = StereoRig::create(std::move(*left), std::move(*right));
    if (!r)
        return r.error();
    b->rig_ = std::move(*r);
    CameraMode mode;
    mode.size_px = cv::Size(int(config.width_px), int(config.height_px));
    mode.exposure_us = config.exposure_us;
    mode.gain = config.gain;
    mode.buffer_count = config.buffers;
    mode.trigger = TriggerMode::external;
    if (auto st = b->rig_->configure(mode); !st)
        return st.error();
    gpiod::GpiodTriggerConfig tc;
    tc.chip = config.chip;
    (config.master ? tc.output_line : tc.input_line) = std::to_string(config.line);
    auto t = gpiod::GpiodTrigger::open(tc);
    if (!t)
        return t.error();
    b->trigger_ = std::move(*t);
    return b;
}

Status DeviceBoard::start() {
    // Cameras first, then the trigger: an external-trigger camera waits for its first edge.
    if (auto st = rig_->start(); !st)
        return st;
    return trigger_->start_pulses(config_.train);
}

Status DeviceBoard::stop() {
    Status t = trigger_->stop_pulses();
    Status c = rig_->stop();
    return t ? c : t;
}

bool DeviceBoard::train_finished() {
    return config_.train.count > 0 && trigger_->counters().pulses >= config_.train.count;
}

}  // namespace skincap::hal::device
