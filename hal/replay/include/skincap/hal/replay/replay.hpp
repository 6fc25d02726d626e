// SPDX-License-Identifier: Apache-2.0
// Replay backend: plays a recorded take (core::TakeReader) through the Camera and Trigger
// interfaces, so the code that runs on live frames runs on recordings unchanged.
//
// Frames and edges carry their recorded sequence numbers and timestamps (frames.csv), not the
// replay clock's: pairing and reconstruction see exactly what was recorded. Pacing:
//   paced     each item is delivered when as much time has passed on the Clock since start()
//             as passed in the recording since its first item (frames.csv timestamps);
//   unpaced   as fast as the application takes them.
// A take without frames.csv replays with sequence = index and timestamps at fallback_rate_hz.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>

#include "skincap/core/io/take.hpp"
#include "skincap/hal/backend/buffer_pool.hpp"
#include "skincap/hal/camera.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/trigger.hpp"

namespace skincap::hal::replay {

// One open take, shared by the replay cameras and trigger of a rig. It keeps the last two pairs it
// decoded, so the left and right cameras decode each pair once between them.
class ReplaySource {
  public:
    static Result<std::shared_ptr<ReplaySource>> open(const std::filesystem::path& take_dir,
                                                      double fallback_rate_hz = 60.0);
    static std::shared_ptr<ReplaySource> adopt(std::unique_ptr<core::TakeReader> reader,
                                               double fallback_rate_hz = 60.0);

    const core::TakeReader& take() const { return *reader_; }
    size_t frame_count() const { return reader_->frame_count(); }
    cv::Size image_size() const { return reader_->calibration().image_size; }
    // Recorded (or synthesised) metadata of frame i.
    core::PairMeta meta(size_t i) const;
    // The recording's time origin: the earliest timestamp of frame 0 [ns].
    int64_t origin_ns() const;
    // Copies view 0/1 of frame i into out (already of image_size: no allocation).
    Status read_view(size_t i, int view, cv::Mat& out);

  private:
    ReplaySource(std::unique_ptr<core::TakeReader> reader, double fallback_rate_hz);
    std::unique_ptr<core::TakeReader> reader_;
    double fallback_rate_hz_;
    std::mutex mu_;
    struct Cached {
        size_t index = SIZE_MAX;
        core::TakeFrame frame;
    } cache_[2];
    int next_slot_ = 0;
};

struct ReplayCameraConfig {
    std::string id = "replay";
    int view = 0;  // 0 left, 1 right
    bool paced = true;
};

// Free-running by nature (external trigger: not_supported). When every buffer is held, a paced
// camera drops the frame and counts it (as a live one would); an unpaced one answers
// Errc::unavailable until a frame is released, losing nothing. not_found after the last frame.
class ReplayCamera final : public Camera {
  public:
    // Borrows clock: it must outlive the camera.
    static Result<std::unique_ptr<ReplayCamera>> create(std::shared_ptr<ReplaySource> source,
                                                        Clock& clock,
                                                        const ReplayCameraConfig& config);

    const std::string& id() const override { return config_.id; }
    // size_px must be the take's image size, trigger free_run, format mono8.
    Status configure(const CameraMode& mode) override;
    const CameraMode& mode() const override { return mode_; }
    Status start() override;
    Status stop() override;
    Result<Frame> wait_frame(int64_t timeout_ns) override;
    CameraCounters counters() const override;

    // Next frame index to play.
    size_t position() const;

  private:
    ReplayCamera(std::shared_ptr<ReplaySource> source, Clock& clock,
                 const ReplayCameraConfig& config);
    std::shared_ptr<ReplaySource> source_;
    Clock& clock_;
    ReplayCameraConfig config_;
    mutable std::mutex mu_;
    CameraMode mode_;
    std::shared_ptr<BufferPool> pool_;
    bool running_ = false;
    size_t next_ = 0;
    int64_t start_ns_ = 0;
    CameraCounters counters_;
};

struct ReplayTriggerConfig {
    std::string id = "replay-trigger";
    bool paced = true;
};

// The recorded trigger edges (frames.csv trigger_seq, trigger_ns) through Trigger::wait_edge;
// it cannot drive pulses (not_supported). Starts with start(), like the cameras.
class ReplayTrigger final : public Trigger {
  public:
    static Result<std::unique_ptr<ReplayTrigger>> create(std::shared_ptr<ReplaySource> source,
                                                         Clock& clock,
                                                         const ReplayTriggerConfig& config);
    const std::string& id() const override { return config_.id; }
    Status start();
    Result<TriggerEdge> wait_edge(int64_t timeout_ns) override;
    TriggerCounters counters() const override;

  private:
    ReplayTrigger(std::shared_ptr<ReplaySource> source, Clock& clock,
                  const ReplayTriggerConfig& config);
    std::shared_ptr<ReplaySource> source_;
    Clock& clock_;
    ReplayTriggerConfig config_;
    mutable std::mutex mu_;
    bool running_ = false;
    size_t next_ = 0;
    int64_t start_ns_ = 0;
    TriggerCounters counters_;
};

}  // namespace skincap::hal::replay
