// SPDX-License-Identifier: Apache-2.0
// The box's cameras through libcamera (Debian 12: 0.0.3): two IMX296 chosen by id or by model,
// both in the same mode (8-bit mono: the Y plane of the ISP's output, or R8 where the pipeline
// offers it), fixed exposure and gain with auto-exposure off. Frames are views on the completed
// request's mmapped dmabuf, never copied; releasing a Frame re-queues its request (rpicam-apps'
// CompletedRequest). A camera that delivers nothing for frame_timeout_ns while running is stopped
// and started again, counted in CameraCounters::restarts.
// libcamera types stay in src/: users of this header need no libcamera include path.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/camera.hpp"

namespace skincap::hal::libcamera {

struct CameraInfo {
    std::string id;     // libcamera's id (the sensor's device-tree path on a Pi)
    std::string model;  // properties::Model, e.g. "imx296"
};

// The process's libcamera CameraManager (libcamera allows one): shared by the cameras, and kept
// alive by them and by their frames.
class LibcameraSession {
  public:
    // Starts the manager; io_error if libcamera cannot enumerate.
    static Result<std::shared_ptr<LibcameraSession>> start();
    ~LibcameraSession();
    LibcameraSession(const LibcameraSession&) = delete;
    LibcameraSession& operator=(const LibcameraSession&) = delete;

    std::vector<CameraInfo> cameras() const;

    struct Impl;
    Impl& impl() { return *impl_; }

  private:
    explicit LibcameraSession(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

struct CameraSelector {
    std::string id;                // exact libcamera id; when set, model and index are ignored
    std::string model = "imx296";  // case-insensitive
    uint32_t index = 0;  // among the cameras of that model, ordered by id (0 left, 1 right)
};

// Which of `cameras` the selector names: not_found naming what was looked for and what libcamera
// sees ("no camera with model 'imx296' (index 1) found; libcamera sees 1 camera: ...").
Result<size_t> select_camera(const std::vector<CameraInfo>& cameras, const CameraSelector& select);

struct LibcameraCameraConfig {
    std::string name = "camera";  // for id() and messages, e.g. "left"
    CameraSelector select;
    int64_t frame_timeout_ns = 1'000'000'000;  // 0: never restart
};

class LibcameraCamera final : public Camera {
  public:
    // Finds and acquires the camera (not_found / unavailable when busy).
    static Result<std::unique_ptr<LibcameraCamera>> open(std::shared_ptr<LibcameraSession> session,
                                                         const LibcameraCameraConfig& config);
    ~LibcameraCamera() override;
    LibcameraCamera(const LibcameraCamera&) = delete;
    LibcameraCamera& operator=(const LibcameraCamera&) = delete;

    const std::string& id() const override { return id_; }
    // 8-bit mono at size_px exactly (not_supported otherwise); unavailable while running or while
    // the application still holds frames of the previous configuration.
    Status configure(const CameraMode& mode) override;
    const CameraMode& mode() const override;
    Status start() override;
    Status stop() override;
    Result<Frame> wait_frame(int64_t timeout_ns) override;
    // Applied to the next requests queued.
    Status set_controls(uint32_t exposure_us, double gain) override;
    CameraCounters counters() const override;

    const CameraInfo& info() const { return info_; }
    // The pixel format libcamera gave ("R8", "YUV420", ...), after configure().
    std::string pixel_format() const;

    struct Core;

  private:
    LibcameraCamera(std::shared_ptr<Core> core, std::string id, CameraInfo info);
    std::shared_ptr<Core> core_;
    std::string id_;
    CameraInfo info_;
};

}  // namespace skincap::hal::libcamera
