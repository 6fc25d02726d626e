// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/replay/replay.hpp"

#include <algorithm>
#include <cmath>

namespace skincap::hal::replay {
namespace {

// Waits on the clock until due_ns, but no longer than timeout_ns: false on timeout.
bool wait_until_due(Clock& clock, int64_t due_ns, int64_t timeout_ns) {
    const int64_t now = clock.now_ns();
    if (due_ns <= now) {
        return true;
    }
    if (due_ns - now > std::max<int64_t>(0, timeout_ns)) {
        clock.sleep_until_ns(now + std::max<int64_t>(0, timeout_ns));
        return false;
    }
    clock.sleep_until_ns(due_ns);
    return true;
}

}  // namespace

// --- ReplaySource ---

Result<std::shared_ptr<ReplaySource>> ReplaySource::open(const std::filesystem::path& take_dir,
                                                         double fallback_rate_hz) {
    auto reader = core::TakeReader::open(take_dir);
    if (!reader) {
        return reader.error();
    }
    return adopt(std::move(*reader), fallback_rate_hz);
}

std::shared_ptr<ReplaySource> ReplaySource::adopt(std::unique_ptr<core::TakeReader> reader,
                                                  double fallback_rate_hz) {
    return std::shared_ptr<ReplaySource>(new ReplaySource(std::move(reader), fallback_rate_hz));
}

ReplaySource::ReplaySource(std::unique_ptr<core::TakeReader> reader, double fallback_rate_hz)
    : reader_(std::move(reader)), fallback_rate_hz_(fallback_rate_hz > 0 ? fallback_rate_hz : 60) {}

core::PairMeta ReplaySource::meta(size_t i) const {
    if (reader_->has_metadata()) {
        return reader_->meta(i);
    }
    core::PairMeta m;
    m.index = m.trigger_seq = m.left_seq = m.right_seq = i;
    m.trigger_ns = m.left_ts_ns = m.right_ts_ns =
        std::llround(static_cast<double>(i) * 1e9 / fallback_rate_hz_);
    return m;
}

int64_t ReplaySource::origin_ns() const {
    if (frame_count() == 0) {
        return 0;
    }
    const auto m = meta(0);
    return std::min({m.trigger_ns, m.left_ts_ns, m.right_ts_ns});
}

Status ReplaySource::read_view(size_t i, int view, cv::Mat& out) {
    std::lock_guard lock(mu_);
    Cached* hit = nullptr;
    for (auto& c : cache_) {
        if (c.index == i) {
            hit = &c;
        }
    }
    if (hit == nullptr) {
        auto f = reader_->read_frame(i);
        if (!f) {
            return f.error();
        }
        hit = &cache_[next_slot_];
        next_slot_ = 1 - next_slot_;
        hit->index = i;
        hit->frame = std::move(*f);
    }
    const cv::Mat& src = view == 0 ? hit->frame.left : hit->frame.right;
    if (src.size() != out.size() || src.type() != out.type()) {
        return make_error(Errc::internal, reader_->dir().string() + ": frame " + std::to_string(i) +
                                              " does not match the camera's buffers");
    }
    src.copyTo(out);
    return {};
}

// --- ReplayCamera ---

Result<std::unique_ptr<ReplayCamera>> ReplayCamera::create(std::shared_ptr<ReplaySource> source,
                                                           Clock& clock,
                                                           const ReplayCameraConfig& config) {
    if (source == nullptr) {
        return make_error(Errc::invalid_argument, config.id + ": no take");
    }
    if (config.view != 0 && config.view != 1) {
        return make_error(Errc::invalid_argument, config.id + ": view must be 0 or 1");
    }
    auto cam = std::unique_ptr<ReplayCamera>(new ReplayCamera(std::move(source), clock, config));
    cam->mode_.size_px = cam->source_->image_size();
    cam->mode_.trigger = TriggerMode::free_run;
    return cam;
}

ReplayCamera::ReplayCamera(std::shared_ptr<ReplaySource> source, Clock& clock,
                           const ReplayCameraConfig& config)
    : source_(std::move(source)), clock_(clock), config_(config) {}

Status ReplayCamera::configure(const CameraMode& mode) {
    if (mode.trigger != TriggerMode::free_run) {
        return make_error(
            Errc::not_supported,
            config_.id + ": a replay plays what was recorded; it cannot be triggered");
    }
    if (mode.format != PixelFormat::mono8) {
        return make_error(Errc::not_supported, config_.id + ": only mono8");
    }
    if (mode.size_px != source_->image_size() || mode.buffer_count < 1) {
        return make_error(Errc::invalid_argument,
                          config_.id + ": size_px must be the take's image size (" +
                              std::to_string(source_->image_size().width) + "x" +
                              std::to_string(source_->image_size().height) +
                              ") and buffer_count >= 1");
    }
    std::lock_guard lock(mu_);
    if (running_) {
        return make_error(Errc::unavailable, config_.id + ": configure while running");
    }
    mode_ = mode;
    pool_ = BufferPool::create(mode.buffer_count, mode.size_px, CV_8UC1);
    return {};
}

Status ReplayCamera::start() {
    std::lock_guard lock(mu_);
    if (pool_ == nullptr) {
        return make_error(Errc::unavailable, config_.id + ": start before configure");
    }
    running_ = true;
    next_ = 0;
    start_ns_ = clock_.now_ns();
    return {};
}

Status ReplayCamera::stop() {
    std::lock_guard lock(mu_);
    running_ = false;
    return {};
}

size_t ReplayCamera::position() const {
    std::lock_guard lock(mu_);
    return next_;
}

Result<Frame> ReplayCamera::wait_frame(int64_t timeout_ns) {
    // The lock is held across the pacing wait: one application thread waits on a camera.
    std::lock_guard lock(mu_);
    while (true) {
        if (!running_) {
            return make_error(Errc::unavailable, config_.id + ": stopped");
        }
        if (next_ >= source_->frame_count()) {
            return make_error(Errc::not_found, config_.id + ": end of take");
        }
        const auto m = source_->meta(next_);
        FrameInfo info;
        info.sequence = config_.view == 0 ? m.left_seq : m.right_seq;
        info.timestamp_ns = config_.view == 0 ? m.left_ts_ns : m.right_ts_ns;
        info.exposure_us = m.exposure_us;
        info.gain = mode_.gain;
        if (config_.paced &&
            !wait_until_due(clock_, start_ns_ + info.timestamp_ns - source_->origin_ns(),
                            timeout_ns)) {
            return make_error(Errc::timeout, config_.id + ": next frame not yet due");
        }
        auto buffer = pool_->acquire();
        if (!buffer) {
            if (!config_.paced) {
                return make_error(Errc::unavailable,
                                  config_.id + ": every buffer is held; release frames");
            }
            ++counters_.dropped_no_buffer;  // its time has come and gone, as on a live camera
            ++next_;
            continue;
        }
        if (auto st = source_->read_view(next_, config_.view, pool_->buffer(*buffer)); !st) {
            pool_->recycle(*buffer);
            ++counters_.dropped_other;
            ++next_;
            return st.error();
        }
        ++next_;
        ++counters_.frames;
        return pool_->make_frame(*buffer, info);
    }
}

CameraCounters ReplayCamera::counters() const {
    std::lock_guard lock(mu_);
    return counters_;
}

// --- ReplayTrigger ---

Result<std::unique_ptr<ReplayTrigger>> ReplayTrigger::create(std::shared_ptr<ReplaySource> source,
                                                             Clock& clock,
                                                             const ReplayTriggerConfig& config) {
    if (source == nullptr) {
        return make_error(Errc::invalid_argument, config.id + ": no take");
    }
    return std::unique_ptr<ReplayTrigger>(new ReplayTrigger(std::move(source), clock, config));
}

ReplayTrigger::ReplayTrigger(std::shared_ptr<ReplaySource> source, Clock& clock,
                             const ReplayTriggerConfig& config)
    : source_(std::move(source)), clock_(clock), config_(config) {}

Status ReplayTrigger::start() {
    std::lock_guard lock(mu_);
    running_ = true;
    next_ = 0;
    start_ns_ = clock_.now_ns();
    return {};
}

Result<TriggerEdge> ReplayTrigger::wait_edge(int64_t timeout_ns) {
    std::lock_guard lock(mu_);
    if (!running_) {
        return make_error(Errc::unavailable, config_.id + ": not started");
    }
    if (next_ >= source_->frame_count()) {
        return make_error(Errc::not_found, config_.id + ": end of take");
    }
    const auto m = source_->meta(next_);
    if (config_.paced &&
        !wait_until_due(clock_, start_ns_ + m.trigger_ns - source_->origin_ns(), timeout_ns)) {
        return make_error(Errc::timeout, config_.id + ": next edge not yet due");
    }
    ++next_;
    ++counters_.edges;
    return TriggerEdge{m.trigger_seq, m.trigger_ns};
}

TriggerCounters ReplayTrigger::counters() const {
    std::lock_guard lock(mu_);
    return counters_;
}

}  // namespace skincap::hal::replay
