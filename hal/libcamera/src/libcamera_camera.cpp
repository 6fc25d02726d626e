// SPDX-License-Identifier: Apache-2.0
// libcamera backend. Threads: libcamera's (request completion), the application's (wait_frame,
// Frame release, start/stop) and one watchdog per running camera. Locks: ctl_mu_ serialises
// start/stop/restart (never held by the completion handler: Camera::stop() waits for it);
// mu_ guards request states and counters (never held while calling into libcamera's stop/start).
#include "skincap/hal/libcamera/libcamera_camera.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>

#include <libcamera/libcamera.h>

#include "skincap/hal/backend/frame_queue.hpp"

namespace skincap::hal::libcamera {

namespace lc = ::libcamera;

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

int64_t steady_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

std::string seen(const std::vector<CameraInfo>& cams) {
    std::string s = "libcamera sees " + std::to_string(cams.size()) +
                    (cams.size() == 1 ? " camera" : " cameras");
    for (size_t i = 0; i < cams.size(); ++i) {
        s += (i == 0 ? ": " : ", ") + cams[i].id + " (" + cams[i].model + ")";
    }
    return s;
}

std::string errstr(int negative_errno) {
    return std::strerror(-negative_errno);
}

}  // namespace

// ---- session ----------------------------------------------------------------------------------

struct LibcameraSession::Impl {
    lc::CameraManager manager;
};

LibcameraSession::LibcameraSession(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

LibcameraSession::~LibcameraSession() {
    impl_->manager.stop();
}

Result<std::shared_ptr<LibcameraSession>> LibcameraSession::start() {
    auto impl = std::make_unique<Impl>();
    if (const int r = impl->manager.start(); r < 0) {
        return make_error(Errc::io_error, "libcamera " + lc::CameraManager::version() +
                                              ": camera manager did not start: " + errstr(r));
    }
    return std::shared_ptr<LibcameraSession>(new LibcameraSession(std::move(impl)));
}

std::vector<CameraInfo> LibcameraSession::cameras() const {
    std::vector<CameraInfo> out;
    for (const auto& cam : impl_->manager.cameras()) {
        out.push_back(
            CameraInfo{cam->id(), cam->properties().get(lc::properties::Model).value_or("?")});
    }
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
    return out;
}

Result<size_t> select_camera(const std::vector<CameraInfo>& cameras, const CameraSelector& select) {
    if (!select.id.empty()) {
        for (size_t i = 0; i < cameras.size(); ++i) {
            if (cameras[i].id == select.id) {
                return i;
            }
        }
        return make_error(Errc::not_found,
                          "no camera with id '" + select.id + "' found; " + seen(cameras));
    }
    std::vector<size_t> match;
    for (size_t i = 0; i < cameras.size(); ++i) {
        if (lower(cameras[i].model) == lower(select.model)) {
            match.push_back(i);
        }
    }
    // By id, so index 0 and 1 name the same sensors on every boot.
    std::sort(match.begin(), match.end(),
              [&](size_t a, size_t b) { return cameras[a].id < cameras[b].id; });
    if (select.index >= match.size()) {
        return make_error(Errc::not_found,
                          "no camera with model '" + select.model + "'" +
                              (select.index > 0 ? " (index " + std::to_string(select.index) + ")"
                                                : std::string()) +
                              " found; " + seen(cameras));
    }
    return match[select.index];
}

// ---- camera core ------------------------------------------------------------------------------

// Owns the libcamera camera, its buffers and requests; frames keep it alive (they recycle into it),
// so it outlives the LibcameraCamera when the application still holds frames.
struct LibcameraCamera::Core final : public BufferRecycler,
                                     public std::enable_shared_from_this<Core> {
    enum class State { idle, queued, held };
    struct Mapping {
        void* base = MAP_FAILED;
        size_t length = 0;
        uint8_t* data = nullptr;  // plane 0 (Y, or the only plane of R8)
    };

    std::shared_ptr<LibcameraSession> session;  // the manager outlives the camera
    std::shared_ptr<lc::Camera> camera;
    std::string name;
    int64_t timeout_ns = 0;

    std::mutex ctl_mu;
    CameraMode mode;
    bool configured = false;
    std::unique_ptr<lc::CameraConfiguration> config;
    lc::Stream* stream = nullptr;
    std::unique_ptr<lc::FrameBufferAllocator> allocator;
    std::vector<std::unique_ptr<lc::Request>> requests;
    std::vector<Mapping> maps;
    cv::Size size;
    size_t stride = 0;
    std::string format;

    mutable std::mutex mu;
    std::vector<State> state;
    bool running = false;  // requests are (re)queued
    bool first = true;     // the first frame since start sets the sequence origin
    uint32_t seq0 = 0, last_seq = 0;
    bool starved = false;  // no request was queued at some point since the last frame
    CameraCounters counters;
    uint32_t exposure_us = 0;
    float gain = 1.0f;
    bool controls_dirty = false;
    std::atomic<int64_t> last_activity_ns{0};

    FrameQueue queue;

    std::thread watchdog;
    std::mutex wd_mu;
    std::condition_variable wd_cv;
    bool wd_stop = false;

    ~Core() {
        stop_camera();
        camera->requestCompleted.disconnect(this);
        // Requests before the buffers they carry, buffers before the camera is released.
        unmap();
        requests.clear();
        allocator.reset();
        config.reset();
        camera->release();
    }

    void unmap() {
        for (auto& m : maps) {
            if (m.base != MAP_FAILED) {
                munmap(m.base, m.length);
            }
        }
        maps.clear();
    }

    bool has_control(const lc::ControlId& id) const {
        return camera->controls().find(&id) != camera->controls().end();
    }

    // Exposure and gain fixed, auto-exposure (and white balance: the sensor is mono) off.
    void fill_controls(lc::ControlList& c, bool with_frame_rate) {
        if (has_control(lc::controls::AeEnable)) {
            c.set(lc::controls::AeEnable, false);
        }
        if (has_control(lc::controls::AwbEnable)) {
            c.set(lc::controls::AwbEnable, false);
        }
        if (has_control(lc::controls::ExposureTime)) {
            c.set(lc::controls::ExposureTime, static_cast<int32_t>(exposure_us));
        }
        if (has_control(lc::controls::AnalogueGain)) {
            c.set(lc::controls::AnalogueGain, gain);
        }
        // Free-run only: in external trigger mode the pulse rate is the frame rate.
        if (with_frame_rate && has_control(lc::controls::FrameDurationLimits)) {
            const auto d = static_cast<int64_t>(1e6 / mode.frame_rate_hz);
            const std::array<int64_t, 2> limits{d, d};
            c.set(lc::controls::FrameDurationLimits, lc::Span<const int64_t, 2>(limits));
        }
    }

    // Caller holds mu. Queues request i (re-used: same buffer).
    void queue_request(size_t i) {
        lc::Request* r = requests[i].get();
        r->reuse(lc::Request::ReuseBuffers);
        if (controls_dirty) {
            fill_controls(r->controls(), false);
            controls_dirty = false;
        }
        if (camera->queueRequest(r) == 0) {
            state[i] = State::queued;
        } else {
            state[i] = State::idle;
            ++counters.dropped_other;
        }
    }

    // Caller holds mu.
    void queue_idle() {
        for (size_t i = 0; i < requests.size(); ++i) {
            if (state[i] == State::idle) {
                queue_request(i);
            }
        }
    }

    void recycle(uint32_t index) noexcept override {
        std::lock_guard lock(mu);
        if (index >= state.size() || state[index] != State::held) {
            return;
        }
        if (running) {
            queue_request(index);
        } else {
            state[index] = State::idle;
        }
    }

    // libcamera's thread.
    void on_complete(lc::Request* req) {
        const auto i = static_cast<size_t>(req->cookie());
        Frame frame;
        {
            std::lock_guard lock(mu);
            if (i >= state.size()) {
                return;
            }
            if (req->status() == lc::Request::RequestCancelled || !running) {
                state[i] = State::idle;  // stop() or a restart: queued again at start
                return;
            }
            last_activity_ns = steady_ns();
            const lc::FrameBuffer* buf = req->findBuffer(stream);
            if (buf == nullptr || buf->metadata().status != lc::FrameMetadata::FrameSuccess) {
                ++counters.dropped_other;
                ++counters.triggers;
                queue_request(i);
                return;
            }
            const lc::FrameMetadata& md = buf->metadata();
            if (first) {
                first = false;
                seq0 = md.sequence;
            } else if (md.sequence > last_seq + 1) {
                // The sensor's sequence skipped: exposures with no request to land in (every
                // buffer held by the application) or lost inside the pipeline.
                const uint64_t lost = md.sequence - last_seq - 1;
                (starved ? counters.dropped_no_buffer : counters.dropped_other) += lost;
                counters.triggers += lost;
            }
            last_seq = md.sequence;
            starved = false;
            ++counters.triggers;

            const lc::ControlList& meta = req->metadata();
            FrameInfo info;
            info.sequence = md.sequence - seq0;
            info.timestamp_ns = meta.get(lc::controls::SensorTimestamp)
                                    .value_or(static_cast<int64_t>(md.timestamp));
            info.exposure_us = static_cast<uint32_t>(
                meta.get(lc::controls::ExposureTime).value_or(static_cast<int32_t>(exposure_us)));
            info.gain = meta.get(lc::controls::AnalogueGain).value_or(gain);
            state[i] = State::held;
            if (std::none_of(state.begin(), state.end(),
                             [](State s) { return s == State::queued; })) {
                starved = true;
            }
            // A view on the dmabuf's mapping: no copy. Releasing the frame re-queues request i.
            cv::Mat view(size, CV_8UC1, maps[i].data, stride);
            frame = Frame(shared_from_this(), static_cast<uint32_t>(i), view, info);
        }
        // Outside mu: a refused push releases the frame, which recycles into mu.
        if (queue.push(std::move(frame))) {
            std::lock_guard lock(mu);
            ++counters.frames;
        }
    }

    Status configure(const CameraMode& m) {
        std::lock_guard ctl(ctl_mu);
        {
            std::lock_guard lock(mu);
            if (running) {
                return make_error(Errc::unavailable, name + ": configure while running");
            }
            if (std::any_of(state.begin(), state.end(), [](State s) { return s == State::held; })) {
                return make_error(Errc::unavailable,
                                  name + ": release every frame before configuring again");
            }
        }
        if (m.format != PixelFormat::mono8) {
            return make_error(Errc::not_supported, name + ": only mono8");
        }
        if (m.size_px.width <= 0 || m.size_px.height <= 0 || m.buffer_count < 1 ||
            (m.trigger == TriggerMode::free_run && !(m.frame_rate_hz > 0))) {
            return make_error(Errc::invalid_argument,
                              name + ": size_px, buffer_count and frame_rate_hz must be positive");
        }
        // Drop the previous configuration's buffers (none is held: checked above).
        requests.clear();
        unmap();
        allocator.reset();
        configured = false;

        // 8-bit mono without a copy: R8 where the pipeline offers it, else the luma plane of
        // the ISP's YUV output (the IMX296 is a mono sensor: luma is the image).
        const std::array<lc::PixelFormat, 3> formats{lc::formats::R8, lc::formats::YUV420,
                                                     lc::formats::NV12};
        std::string tried;
        // A vector converts to both 0.0.3's StreamRoles and later releases' Span<const StreamRole>.
        const std::vector<lc::StreamRole> roles{lc::StreamRole::Viewfinder};
        for (const auto& f : formats) {
            auto cfg = camera->generateConfiguration(roles);
            if (!cfg || cfg->empty()) {
                return make_error(Errc::not_supported, name + ": no viewfinder stream");
            }
            lc::StreamConfiguration& sc = cfg->at(0);
            sc.pixelFormat = f;
            sc.size = lc::Size(static_cast<unsigned>(m.size_px.width),
                               static_cast<unsigned>(m.size_px.height));
            sc.bufferCount = m.buffer_count;
            const auto st = cfg->validate();
            tried += (tried.empty() ? "" : ", ") + f.toString() + " -> " + sc.toString();
            if (st == lc::CameraConfiguration::Invalid || sc.pixelFormat != f ||
                sc.size.width != static_cast<unsigned>(m.size_px.width) ||
                sc.size.height != static_cast<unsigned>(m.size_px.height)) {
                continue;
            }
            config = std::move(cfg);
            break;
        }
        if (!config) {
            return make_error(Errc::not_supported, name + ": no 8-bit mono mode at " +
                                                       std::to_string(m.size_px.width) + "x" +
                                                       std::to_string(m.size_px.height) +
                                                       " (tried " + tried + ")");
        }
        if (const int r = camera->configure(config.get()); r < 0) {
            config.reset();
            return make_error(Errc::io_error, name + ": configure failed: " + errstr(r));
        }
        const lc::StreamConfiguration& sc = config->at(0);
        stream = sc.stream();
        format = sc.pixelFormat.toString();
        size = cv::Size(static_cast<int>(sc.size.width), static_cast<int>(sc.size.height));
        stride = sc.stride;
        allocator = std::make_unique<lc::FrameBufferAllocator>(camera);
        if (const int n = allocator->allocate(stream); n <= 0) {
            allocator.reset();
            return make_error(Errc::io_error, name + ": buffer allocation failed: " + errstr(n));
        }
        for (const auto& buf : allocator->buffers(stream)) {
            const lc::FrameBuffer::Plane& p = buf->planes()[0];
            Mapping map;
            // The whole dmabuf from 0, as planes may share it at offsets.
            map.length = static_cast<size_t>(p.offset) + p.length;
            map.base = mmap(nullptr, map.length, PROT_READ, MAP_SHARED, p.fd.get(), 0);
            if (map.base == MAP_FAILED) {
                const int err = errno;
                requests.clear();
                unmap();
                allocator.reset();
                return make_error(Errc::io_error,
                                  name + ": mmap of a frame buffer failed: " + std::strerror(err));
            }
            map.data = static_cast<uint8_t*>(map.base) + p.offset;
            maps.push_back(map);
            auto req = camera->createRequest(requests.size());
            if (!req || req->addBuffer(stream, buf.get()) != 0) {
                requests.clear();
                unmap();
                allocator.reset();
                return make_error(Errc::io_error, name + ": cannot make a request");
            }
            requests.push_back(std::move(req));
        }
        {
            std::lock_guard lock(mu);
            state.assign(requests.size(), State::idle);
            exposure_us = m.exposure_us;
            gain = static_cast<float>(m.gain);
        }
        queue.reset(requests.size());
        mode = m;
        mode.buffer_count = static_cast<uint32_t>(requests.size());
        configured = true;
        return {};
    }

    // Caller holds ctl_mu.
    Status start_camera() {
        lc::ControlList controls(camera->controls());
        {
            std::lock_guard lock(mu);  // exposure_us and gain may change meanwhile
            fill_controls(controls, mode.trigger == TriggerMode::free_run);
            controls_dirty = false;
        }
        if (const int r = camera->start(&controls); r < 0) {
            return make_error(Errc::io_error, name + ": start failed: " + errstr(r));
        }
        std::lock_guard lock(mu);
        running = true;
        first = true;
        starved = false;
        last_activity_ns = steady_ns();
        queue_idle();
        return {};
    }

    // Caller holds ctl_mu (or is the destructor). Cancelled requests come back as idle.
    void stop_camera() {
        {
            std::lock_guard lock(mu);
            if (!running) {
                return;
            }
            running = false;
        }
        camera->stop();
    }

    Status start() {
        std::lock_guard ctl(ctl_mu);
        if (!configured) {
            return make_error(Errc::unavailable, name + ": start before configure");
        }
        {
            std::lock_guard lock(mu);
            if (running) {
                return {};
            }
        }
        queue.set_open(true);
        if (auto st = start_camera(); !st) {
            queue.set_open(false);
            return st;
        }
        if (timeout_ns > 0) {
            {
                std::lock_guard lock(wd_mu);
                wd_stop = false;
            }
            watchdog = std::thread([this] { watch(); });
        }
        return {};
    }

    Status stop() {
        {
            std::lock_guard lock(wd_mu);
            wd_stop = true;
        }
        wd_cv.notify_all();
        if (watchdog.joinable()) {
            watchdog.join();  // outside ctl_mu: a restart in progress finishes first
        }
        std::lock_guard ctl(ctl_mu);
        stop_camera();
        queue.set_open(false);  // frames still queued go back (idle: not running)
        return {};
    }

    // Restarts a camera that stopped delivering (a sensor that lost sync, a pipeline stall).
    void watch() {
        std::unique_lock lock(wd_mu);
        const auto tick = std::chrono::nanoseconds(std::max<int64_t>(timeout_ns / 4, 1'000'000));
        while (!wd_cv.wait_for(lock, tick, [&] { return wd_stop; })) {
            if (steady_ns() - last_activity_ns < timeout_ns) {
                continue;
            }
            lock.unlock();
            {
                std::lock_guard ctl(ctl_mu);
                stop_camera();
                const bool ok = start_camera().ok();
                std::lock_guard s(mu);
                ++counters.restarts;
                if (!ok) {
                    ++counters.dropped_other;
                    last_activity_ns = steady_ns();  // try again one timeout later
                }
            }
            lock.lock();
        }
    }
};

// ---- camera -----------------------------------------------------------------------------------

LibcameraCamera::LibcameraCamera(std::shared_ptr<Core> core, std::string id, CameraInfo info)
    : core_(std::move(core)), id_(std::move(id)), info_(std::move(info)) {}

LibcameraCamera::~LibcameraCamera() {
    (void)core_->stop();
}

Result<std::unique_ptr<LibcameraCamera>> LibcameraCamera::open(
    std::shared_ptr<LibcameraSession> session, const LibcameraCameraConfig& config) {
    if (!session) {
        return make_error(Errc::invalid_argument, config.name + ": no libcamera session");
    }
    const auto cams = session->cameras();
    auto pick = select_camera(cams, config.select);
    if (!pick) {
        return make_error(pick.error().code, config.name + ": " + pick.error().message);
    }
    const CameraInfo info = cams[*pick];
    auto cam = session->impl().manager.get(info.id);
    if (!cam) {
        return make_error(Errc::not_found, config.name + ": camera " + info.id + " went away");
    }
    if (const int r = cam->acquire(); r < 0) {
        return make_error(Errc::unavailable, config.name + ": camera " + info.id +
                                                 " is in use (another process?): " + errstr(r));
    }
    auto core = std::make_shared<Core>();
    core->session = std::move(session);
    core->camera = std::move(cam);
    core->name = config.name + " (" + info.model + " " + info.id + ")";
    core->timeout_ns = config.frame_timeout_ns;
    core->camera->requestCompleted.connect(core.get(), &Core::on_complete);
    return std::unique_ptr<LibcameraCamera>(
        new LibcameraCamera(std::move(core), config.name, info));
}

Status LibcameraCamera::configure(const CameraMode& mode) {
    return core_->configure(mode);
}

const CameraMode& LibcameraCamera::mode() const {
    return core_->mode;
}

Status LibcameraCamera::start() {
    return core_->start();
}

Status LibcameraCamera::stop() {
    return core_->stop();
}

Result<Frame> LibcameraCamera::wait_frame(int64_t timeout_ns) {
    return core_->queue.pop(timeout_ns);
}

Status LibcameraCamera::set_controls(uint32_t exposure_us, double gain) {
    std::lock_guard lock(core_->mu);
    core_->exposure_us = exposure_us;
    core_->gain = static_cast<float>(gain);
    core_->controls_dirty = true;
    return {};
}

CameraCounters LibcameraCamera::counters() const {
    std::lock_guard lock(core_->mu);
    return core_->counters;
}

std::string LibcameraCamera::pixel_format() const {
    std::lock_guard lock(core_->ctl_mu);
    return core_->format;
}

}  // namespace skincap::hal::libcamera
