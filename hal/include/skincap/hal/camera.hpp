// SPDX-License-Identifier: Apache-2.0
// A camera (one sensor): configure a mode, start, wait for frames, stop. Backends: sim/ (renders a
// scene on a simulated trigger), replay/ (plays a take), libcamera/ (the box's IMX296 pair).
// Backends complete frames on their own thread (libcamera's) or on the trigger's; wait_frame() is
// the only way frames reach the application, so the code above this interface is the same for every
// backend.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/frame.hpp"

namespace skincap::hal {

enum class PixelFormat { mono8 };

enum class TriggerMode {
    external,  // one exposure per trigger edge; the pulse width sets the exposure (IMX296)
    free_run,  // the sensor's own frame timing at frame_rate_hz
};

struct CameraMode {
    cv::Size size_px{1456, 1088};  // IMX296
    PixelFormat format = PixelFormat::mono8;
    uint32_t exposure_us = 4000;  // free-run; external trigger takes it from the pulse width
    double gain = 1.0;
    TriggerMode trigger = TriggerMode::external;
    double frame_rate_hz = 60.0;  // free-run only
    uint32_t buffer_count = 4;    // allocated by configure(); frames hold them until released
};

// Health, PX4 style: faults are counted, never fatal.
struct CameraCounters {
    uint64_t triggers = 0;           // trigger edges seen (external trigger)
    uint64_t frames = 0;             // frames completed and queued for wait_frame()
    uint64_t dropped_no_buffer = 0;  // exposure lost: every buffer was held by the application
    uint64_t dropped_other = 0;      // lost inside the camera (device error, injected fault)
    uint64_t missed_triggers = 0;    // edges the sensor did not respond to (stalled)
    uint64_t restarts = 0;           // restarted after delivering nothing for its frame timeout
};

class Camera {
  public:
    virtual ~Camera() = default;

    virtual const std::string& id() const = 0;

    // Only while stopped. Allocates the buffers. not_supported for a mode the backend lacks.
    virtual Status configure(const CameraMode& mode) = 0;
    virtual const CameraMode& mode() const = 0;
    // Sequence numbers restart at 0 on every start().
    virtual Status start() = 0;
    // Discards frames not yet taken; frames the application holds stay valid.
    virtual Status stop() = 0;

    // The oldest completed frame, waiting up to timeout_ns of real time (0: poll). Errc::timeout
    // when none came, unavailable when stopped, not_found at the end of a finite source.
    virtual Result<Frame> wait_frame(int64_t timeout_ns) = 0;

    // Exposure and gain while running (optional ability).
    virtual Status set_controls(uint32_t /*exposure_us*/, double /*gain*/) {
        return make_error(Errc::not_supported, id() + ": set_controls not supported");
    }

    virtual CameraCounters counters() const = 0;
};

}  // namespace skincap::hal
