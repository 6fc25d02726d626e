// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/sim_camera.hpp"

#include <algorithm>

namespace skincap::hal::sim {

Result<std::unique_ptr<SimCamera>> SimCamera::create(SimLine& line, SceneSource& scene,
                                                     Clock& clock, const SimCameraConfig& config) {
    const auto& f = config.faults;
    if (config.view != 0 && config.view != 1) {
        return make_error(Errc::invalid_argument, config.id + ": view must be 0 or 1");
    }
    if (config.timestamp_jitter_ns < 0 || f.late_delay_ns < 0 || config.readout_ns < -1 ||
        f.drop_probability < 0 || f.drop_probability > 1 || f.late_probability < 0 ||
        f.late_probability > 1) {
        return make_error(Errc::invalid_argument,
                          config.id +
                              ": jitter and delay must be >= 0, readout_ns >= -1, "
                              "probabilities in [0, 1]");
    }
    std::unique_ptr<SimCamera> cam(new SimCamera(line, scene, clock, config));
    cam->token_ = line.subscribe([c = cam.get()](const SimPulse& p) { c->on_pulse(p); });
    return cam;
}

SimCamera::SimCamera(SimLine& line, SceneSource& scene, Clock& clock, const SimCameraConfig& config)
    : line_(line), scene_(scene), clock_(clock), config_(config) {}

SimCamera::~SimCamera() {
    line_.unsubscribe(token_);  // waits for a pulse in flight
    (void)stop();
}

Status SimCamera::configure(const CameraMode& mode) {
    if (mode.trigger != TriggerMode::external) {
        return make_error(Errc::not_supported,
                          config_.id + ": the sim camera exposes on the sim trigger only");
    }
    if (mode.format != PixelFormat::mono8) {
        return make_error(Errc::not_supported, config_.id + ": only mono8");
    }
    if (mode.size_px.width <= 0 || mode.size_px.height <= 0 || mode.buffer_count < 1) {
        return make_error(Errc::invalid_argument,
                          config_.id + ": size_px must be positive and buffer_count >= 1");
    }
    std::lock_guard lock(mu_);
    if (running_) {
        return make_error(Errc::unavailable, config_.id + ": configure while running");
    }
    mode_ = mode;
    // All frame memory is allocated here; frames from an earlier pool keep it alive until released.
    pool_ = BufferPool::create(mode.buffer_count, mode.size_px, CV_8UC1);
    queue_.reset(mode.buffer_count);
    delayed_.clear();
    delayed_.reserve(mode.buffer_count);
    configured_ = true;
    return {};
}

Status SimCamera::start() {
    std::lock_guard lock(mu_);
    if (!configured_) {
        return make_error(Errc::unavailable, config_.id + ": start before configure");
    }
    if (running_) {
        return {};
    }
    trigger_ = sequence_ = 0;
    rng_.seed(config_.faults.seed);  // each start replays the same faults
    running_ = true;
    queue_.set_open(true);
    return {};
}

Status SimCamera::stop() {
    std::vector<Delayed> dropped;
    {
        std::lock_guard lock(mu_);
        running_ = false;
        dropped.swap(delayed_);  // released below, outside the lock
        delayed_.reserve(mode_.buffer_count);
    }
    queue_.set_open(false);
    return {};
}

Result<Frame> SimCamera::wait_frame(int64_t timeout_ns) {
    {
        // Frames held back (late, or not yet read out) come out as soon as they are due.
        std::lock_guard lock(mu_);
        release_due(clock_.now_ns());
    }
    return queue_.pop(timeout_ns);
}

Status SimCamera::set_controls(uint32_t exposure_us, double gain) {
    std::lock_guard lock(mu_);
    mode_.exposure_us = exposure_us;  // used when a pulse carries no width
    mode_.gain = gain;
    return {};
}

CameraCounters SimCamera::counters() const {
    std::lock_guard lock(stats_mu_);
    return counters_;
}

void SimCamera::count(uint64_t CameraCounters::*field) {
    std::lock_guard lock(stats_mu_);
    ++(counters_.*field);
}

void SimCamera::drop_next(uint32_t triggers) {
    std::lock_guard lock(mu_);
    inject_drop_ += triggers;
}

void SimCamera::delay_next(int64_t delay_ns, uint32_t triggers) {
    std::lock_guard lock(mu_);
    inject_late_ += triggers;
    inject_late_ns_ = std::max<int64_t>(0, delay_ns);
}

void SimCamera::stall(uint32_t triggers) {
    std::lock_guard lock(mu_);
    stall_left_ += triggers;
}

void SimCamera::set_scene_epoch_ns(int64_t epoch_ns) {
    std::lock_guard lock(mu_);
    config_.scene_epoch_ns = epoch_ns;
}

uint32_t SimCamera::free_buffers() const {
    std::lock_guard lock(mu_);
    return pool_ ? pool_->free_count() : 0;
}

bool SimCamera::listed(const std::vector<uint64_t>& v, uint64_t k) {
    return std::find(v.begin(), v.end(), k) != v.end();
}

// Caller holds mu_. Moves delayed frames that are due into the queue, oldest first.
void SimCamera::release_due(int64_t now_ns) {
    auto due = [&](const Delayed& d) { return d.due_ns <= now_ns; };
    for (auto& d : delayed_) {
        if (due(d)) {
            (void)queue_.push(std::move(d.frame));
            count(&CameraCounters::frames);
        }
    }
    std::erase_if(delayed_, due);
}

void SimCamera::on_pulse(const SimPulse& pulse) {
    std::shared_ptr<BufferPool> pool;
    uint32_t buffer = 0;
    FrameInfo info;
    int64_t mid_exposure_ns = 0;
    int64_t late_ns = 0;
    cv::Size size;
    {
        std::lock_guard lock(mu_);
        if (!running_) {
            return;
        }
        const uint64_t k = trigger_++;
        count(&CameraCounters::triggers);
        // Every draw happens on every trigger, so one fault does not shift the rest.
        std::uniform_real_distribution<double> u(0.0, 1.0);
        std::uniform_int_distribution<int64_t> jitter(-config_.timestamp_jitter_ns,
                                                      config_.timestamp_jitter_ns);
        const bool drop_random = u(rng_) < config_.faults.drop_probability;
        const bool late_random = u(rng_) < config_.faults.late_probability;
        const int64_t ts_jitter = jitter(rng_);

        release_due(clock_.now_ns());

        const auto& f = config_.faults;
        const bool stalled = k >= f.stall_at_trigger && k - f.stall_at_trigger < f.stall_triggers;
        if (stall_left_ > 0 || stalled) {
            stall_left_ -= stall_left_ > 0 ? 1 : 0;
            count(&CameraCounters::missed_triggers);  // no exposure, no sequence number
            return;
        }
        info.sequence = sequence_++;
        bool drop = drop_random || listed(f.drop_triggers, k);
        if (inject_drop_ > 0) {
            --inject_drop_;
            drop = true;
        }
        if (drop) {
            count(&CameraCounters::dropped_other);
            return;
        }
        if (late_random || listed(f.late_triggers, k)) {
            late_ns = f.late_delay_ns;
        }
        if (inject_late_ > 0) {
            --inject_late_;
            late_ns = inject_late_ns_;
        }
        auto idx = pool_->acquire();
        if (!idx) {
            count(&CameraCounters::dropped_no_buffer);  // as a real camera: no buffer, no frame
            return;
        }
        pool = pool_;
        buffer = *idx;
        size = mode_.size_px;
        // External trigger: the pulse width is the exposure (IMX296 trigger mode).
        info.exposure_us =
            pulse.width_ns > 0 ? static_cast<uint32_t>(pulse.width_ns / 1000) : mode_.exposure_us;
        info.gain = mode_.gain;
        info.timestamp_ns = pulse.rise_ns + config_.latency_ns + ts_jitter;
        mid_exposure_ns =
            info.timestamp_ns + int64_t{info.exposure_us} * 500 - config_.scene_epoch_ns;
    }

    // Rendering is the long part: without the lock, so stop() and counters() need not wait.
    cv::Mat& out = pool->buffer(buffer);
    const uchar* before = out.data;
    scene_.render(config_.view, mid_exposure_ns, pulse.index, out);
    if (out.data != before) {
        // The source reallocated the buffer (wrong size or type): a bug there; never hand it out.
        out.create(size, CV_8UC1);
        pool->recycle(buffer);
        count(&CameraCounters::dropped_other);
        return;
    }
    Frame frame = pool->make_frame(buffer, info);

    std::lock_guard lock(mu_);
    if (!running_ || pool != pool_) {
        return;  // stopped or reconfigured meanwhile: `frame` goes back to its pool
    }
    int64_t due_ns = late_ns > 0 ? clock_.now_ns() + late_ns : 0;
    if (config_.readout_ns >= 0) {
        const int64_t read_ns =
            frame.timestamp_ns() + int64_t{frame.exposure_us()} * 1000 + config_.readout_ns;
        due_ns = std::max(due_ns, read_ns + late_ns);
    }
    if (due_ns > clock_.now_ns()) {
        delayed_.push_back(Delayed{due_ns, std::move(frame)});
        return;
    }
    if (queue_.push(std::move(frame))) {
        count(&CameraCounters::frames);
    }
}

}  // namespace skincap::hal::sim
