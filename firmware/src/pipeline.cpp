#include "skincap/firmware/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include "skincap/core/rest_model.hpp"
#include "skincap/core/scene.hpp"
#include "skincap/core/scoring.hpp"
#include "skincap/core/take.hpp"
#include "skincap/core/tracker.hpp"
#include "skincap/firmware/bounded_queue.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/paired_capture.hpp"
#include "skincap/hal/sim/prerendered_source.hpp"
#include "skincap/hal/sim/sim_rig.hpp"
#if SKINCAP_HAVE_DEVICES
#include "skincap/hal/gpiod/gpiod_trigger.hpp"
#include "skincap/hal/libcamera/libcamera_camera.hpp"
#endif
#include "skincap/net/udp_publisher.hpp"

namespace skincap::firmware {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

constexpr int64_t kSensorLatencyNs = 150'000;  // trigger edge -> sensor timestamp (IMX296)
constexpr size_t kWindow = 1000;               // latency / step-time samples kept

core::PairingConfig pairing_config(double rate_hz) {
    core::PairingConfig p;
    p.expected_latency_ns = kSensorLatencyNs;
    // Wide enough for trigger and timestamp jitter, well below half a period.
    p.tolerance_ns = std::min<int64_t>(2'000'000, static_cast<int64_t>(0.2e9 / rate_hz));
    // Undecided edges hold the other camera's frames, and so its buffers: while one camera is
    // stalled, a deep pending list would starve the other of buffers (pairs queue + pending <
    // cameras.buffers). 4 edges is 67 ms at 60 Hz, far more than a frame's delivery takes.
    p.max_pending_edges = 4;
    p.max_pending_frames = 3;
    p.max_ready_pairs = 8;
    // A complete pair goes to the core at once (a duplicate frame arriving later is only
    // counted): waiting one edge to settle would cost a whole frame period of latency.
    p.settle_edges = 0;
    return p;
}

// What the recorder writes: the pair's images copied (the camera's buffers go back at once).
struct RecordItem {
    core::FrameMeta meta;
    cv::Mat left, right;
};

std::string utc_stamp() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
    return buf;
}

int64_t pct(std::vector<int64_t> v, double p) {
    if (v.empty())
        return 0;
    const size_t k = std::min(v.size() - 1, size_t(p / 100.0 * double(v.size())));
    std::nth_element(v.begin(), v.begin() + long(k), v.end());
    return v[k];
}

}  // namespace

struct Pipeline::Impl {
    DaemonConfig cfg;
    hal::SystemClock clock;
    std::optional<core::SuitScene> scene;
    std::unique_ptr<hal::sim::PrerenderedSource> source;
    std::unique_ptr<hal::sim::SimRig> sim;
    std::unique_ptr<hal::StereoRig> device_rig;  // hardware backend
    std::unique_ptr<hal::Trigger> device_trigger;
    hal::StereoRig* rig = nullptr;
    hal::Trigger* trigger = nullptr;
    core::StereoCalibration calib;
    core::FabricInfo fabric;
    std::unique_ptr<hal::PairedCapture> capture;
    std::unique_ptr<net::MeshPublisher> publisher;
    std::unique_ptr<core::TakeWriter> writer;

    BoundedQueue<hal::StereoFrame> pairs{4};
    BoundedQueue<RecordItem> records{16};
    std::thread capture_thread, core_thread, record_thread;
    std::atomic<bool> stop_requested{false}, capture_done{false}, started{false}, stopped{false};
    std::atomic<bool> first_published{false};

    // Sim only: every frame scored against the scene's ground truth at the instant it shows.
    core::Scorer scorer;
    bool scoring = false;

    mutable std::mutex mu;  // guards health and the sample windows
    Health h;
    std::vector<int64_t> latency_ns, step_ns;
    int64_t first_trigger_ns = -1;
    size_t sample_next = 0;

    explicit Impl(const DaemonConfig& c)
        : cfg(c), pairs(c.queues.pairs), records(c.queues.record) {}

    Status build_sim();
    Status build_hardware();
    Status open_outputs();
    void capture_loop();
    void core_loop();
    void record_loop();
    Status load_or_learn_rest(const hal::StereoFrame& p, std::unique_ptr<core::Tracker>& tracker,
                              uint64_t& next_index);
    void count(const std::function<void(Health&)>& f) {
        std::lock_guard<std::mutex> lock(mu);
        f(h);
    }
};

Status Pipeline::Impl::build_sim() {
    const auto scenario = core::scenario_from_name(cfg.sim.scenario);
    if (!scenario)
        return make_error(Errc::invalid_argument,
                          "sim.scenario: unknown '" + cfg.sim.scenario + "'");
    core::SceneConfig sc;
    sc.scenario = *scenario;
    sc.seed = cfg.sim.seed;
    sc.square_mm = cfg.sim.square_mm;
    auto s = core::SuitScene::create(sc);
    if (!s)
        return s.error();
    scene.emplace(std::move(*s));
    calib = scene->calibration();
    fabric = scene->fabric();
    spdlog::info("sim: rendering {} frames of scenario '{}' ahead of time",
                 cfg.sim.prerender_frames, cfg.sim.scenario);
    uint32_t last_decile = 0;
    source = std::make_unique<hal::sim::PrerenderedSource>(
        *scene, cfg.sim.prerender_frames, cfg.trigger.rate_hz, cfg.cameras.exposure_us,
        [&](uint32_t k, uint32_t n) {
            if (k * 10 / n != last_decile) {
                last_decile = k * 10 / n;
                spdlog::info("sim: rendered {}/{} frames", k, n);
            }
        });
    hal::sim::SimRigConfig rc;
    rc.mode.size_px = scene->config().image_size;
    rc.mode.exposure_us = cfg.cameras.exposure_us;
    rc.mode.buffer_count = cfg.cameras.buffers;
    rc.train = hal::PulseTrain{cfg.trigger.rate_hz, cfg.cameras.exposure_us, cfg.max_frames};
    const auto& f = cfg.sim.faults;
    rc.trigger.faults.seed = cfg.sim.seed;
    rc.trigger.faults.jitter_ns = int64_t(f.jitter_us * 1000.0);
    for (auto* cam : {&rc.left, &rc.right}) {
        cam->latency_ns = kSensorLatencyNs;
        cam->timestamp_jitter_ns = 20'000;
        cam->faults.drop_probability = f.drop_probability;
        cam->faults.seed = cfg.sim.seed * 2 + (cam == &rc.left ? 1 : 2);
    }
    if (f.stall_frames > 0) {
        rc.left.faults.stall_at_trigger = f.stall_left_at;
        rc.left.faults.stall_triggers = f.stall_frames;
    }
    auto r = hal::sim::SimRig::create(rc, *source, clock);
    if (!r)
        return r.error();
    sim = std::move(*r);
    rig = &sim->cameras();
    trigger = &sim->trigger();
    return {};
}

Status Pipeline::Impl::build_hardware() {
#if SKINCAP_HAVE_DEVICES
    if (cfg.cameras.calibration.empty())
        return make_error(
            Errc::invalid_argument,
            cfg.source.string() + ": cameras.calibration: needed by backend: hardware");
    auto c = core::read_calibration(cfg.cameras.calibration);
    if (!c)
        return make_error(c.error().code, "cameras.calibration: " + c.error().message);
    calib = *c;
    fabric.square_mm = cfg.fabric_square_mm;
    auto session = hal::libcamera::LibcameraSession::start();
    if (!session)
        return session.error();
    // A name starting with '/' is a libcamera id (a device-tree path); anything else a model,
    // the two cameras of one model told apart by their order of ids.
    auto selector = [](const std::string& name, uint32_t index) {
        hal::libcamera::CameraSelector sel;
        if (!name.empty() && name[0] == '/')
            sel.id = name;
        else if (!name.empty())
            sel.model = name;
        sel.index = index;
        return sel;
    };
    hal::libcamera::LibcameraCameraConfig lc, rc;
    lc.name = "left";
    rc.name = "right";
    lc.select = selector(cfg.cameras.left, 0);
    rc.select =
        selector(cfg.cameras.right,
                 cfg.cameras.right == cfg.cameras.left || cfg.cameras.right.empty() ? 1 : 0);
    lc.frame_timeout_ns = rc.frame_timeout_ns = int64_t(cfg.cameras.timeout_ms) * 1'000'000;
    auto left = hal::libcamera::LibcameraCamera::open(*session, lc);
    if (!left)
        return left.error();
    auto right = hal::libcamera::LibcameraCamera::open(*session, rc);
    if (!right)
        return right.error();
    auto r = hal::StereoRig::create(std::move(*left), std::move(*right));
    if (!r)
        return r.error();
    device_rig = std::move(*r);
    hal::CameraMode mode;
    mode.size_px = cv::Size(int(cfg.cameras.width_px), int(cfg.cameras.height_px));
    mode.exposure_us = cfg.cameras.exposure_us;
    mode.gain = cfg.cameras.gain;
    mode.buffer_count = cfg.cameras.buffers;
    mode.trigger = hal::TriggerMode::external;
    if (auto st = device_rig->configure(mode); !st)
        return st;
    hal::gpiod::GpiodTriggerConfig tc;
    tc.chip = cfg.trigger.chip;
    (cfg.trigger.role == "master" ? tc.output_line : tc.input_line) =
        std::to_string(cfg.trigger.line);
    auto t = hal::gpiod::GpiodTrigger::open(tc);
    if (!t)
        return t.error();
    device_trigger = std::move(*t);
    rig = device_rig.get();
    trigger = device_trigger.get();
    return {};
#else
    return make_error(Errc::not_supported,
                      cfg.source.string() +
                          ": backend: hardware: this skincapd was built without the libcamera and "
                          "gpiod backends (SKINCAP_WITH_LIBCAMERA, SKINCAP_WITH_GPIOD)");
#endif
}

Status Pipeline::Impl::open_outputs() {
    std::error_code ec;
    fs::create_directories(cfg.state_dir, ec);
    if (ec)
        return make_error(Errc::io_error, "state_dir " + cfg.state_dir.string() +
                                              ": cannot create: " + ec.message());
    net::MeshPublisherOptions po;
    po.transport.destination = cfg.stream.destination;
    po.transport.interface_address = cfg.stream.interface_address;
    po.encoder.keyframe_interval = cfg.stream.keyframe_interval;
    po.box_name = cfg.stream.box_name;
    po.frame_rate_mhz = uint32_t(cfg.trigger.rate_hz * 1000.0 + 0.5);
    auto pub = net::MeshPublisher::open(po, [this] { return clock.now_ns(); });
    if (!pub)
        return make_error(pub.error().code, "stream.destination " + cfg.stream.destination + ": " +
                                                pub.error().message);
    publisher = std::move(*pub);
    if (!cfg.record_dir.empty()) {
        fs::create_directories(cfg.record_dir, ec);
        const fs::path take = cfg.record_dir / (cfg.stream.box_name + "-" + utc_stamp());
        auto w = core::TakeWriter::create(take, calib, fabric);
        if (!w)
            return make_error(w.error().code, "record_dir: " + w.error().message);
        writer = std::move(*w);
        spdlog::info("recording the raw take to {}", take.string());
    }
    return {};
}

void Pipeline::Impl::capture_loop() {
    while (!stop_requested) {
        // A short wait: frames of an edge arrive an exposure after it, and are paired (and the
        // core can start) as soon as this loop takes them, not at the next edge.
        auto st = capture->poll(1'000'000);
        if (!st) {
            spdlog::error("capture: {}", st.error().message);
            break;
        }
        while (auto p = capture->pop_pair()) {
            const bool dropped = pairs.push(std::move(*p));
            count([&](Health& x) {
                ++x.paired;
                x.pairs_dropped += dropped;
            });
        }
        // A finite pulse train (max_frames) ends the capture once its last frames are paired.
        const bool train_done =
            cfg.max_frames > 0 &&
            (sim ? !sim->trigger().running() : trigger->counters().pulses >= cfg.max_frames);
        if (train_done) {
            // The last pulse's frames are an exposure and a readout away: keep taking frames
            // for a few periods before the pairing decides the last edges.
            const int64_t until = clock.now_ns() + int64_t(3e9 / cfg.trigger.rate_hz) + 20'000'000;
            while (clock.now_ns() < until) {
                (void)capture->poll(1'000'000);
                while (auto p = capture->pop_pair()) {
                    const bool dropped = pairs.push(std::move(*p));
                    count([&](Health& x) {
                        ++x.paired;
                        x.pairs_dropped += dropped;
                    });
                }
            }
            (void)capture->poll(0);
            capture->flush();
            while (auto p = capture->pop_pair()) {
                const bool dropped = pairs.push(std::move(*p));
                count([&](Health& x) {
                    ++x.paired;
                    x.pairs_dropped += dropped;
                });
            }
            break;
        }
    }
    capture_done = true;
    pairs.close();
}

Status Pipeline::Impl::load_or_learn_rest(const hal::StereoFrame& p,
                                          std::unique_ptr<core::Tracker>& tracker,
                                          uint64_t& next_index) {
    const fs::path file = cfg.state_dir / "rest_model.yml";
    std::optional<core::RestModel> rest;
    bool from_state = false;
    if (fs::exists(file)) {
        auto r = core::RestModel::load(file);
        if (r) {
            rest.emplace(std::move(*r));
            from_state = true;
        } else {
            spdlog::warn("{}: {}; learning a new rest pose", file.string(), r.error().message);
        }
    }
    if (!rest) {
        count([](Health& x) { x.state = "waiting for rest pose"; });
        auto r = core::rest_model_from_images(p.left.image(), p.right.image(), calib,
                                              fabric.square_mm, {}, {});
        if (!r)
            return r.error();
        if (auto st = r->save(file); !st)
            spdlog::warn("rest model not persisted: {}", st.error().message);
        rest.emplace(std::move(*r));
    }
    auto t = core::Tracker::create(*rest, calib, {});
    if (!t)
        return t.error();
    tracker = std::move(*t);
    // A resumed tracker starts from the rest positions as its previous frame: frame 0 is the
    // rest pose itself only when it was just learned from this pair.
    next_index = from_state ? 1 : 0;
    spdlog::info(
        "rest model {} ({} corners, mu {:.3f} mm, sigma {:.3f} mm)",
        from_state ? "loaded from " + file.string() : "learned and saved to " + file.string(),
        rest->topology->vertex_count(), rest->mu_mm, rest->sigma_mm);
    count([&](Health& x) {
        x.rest_from_state = from_state;
        x.state = "tracking";
    });
    return {};
}

void Pipeline::Impl::core_loop() {
    std::unique_ptr<core::Tracker> tracker;
    uint64_t index = 0;
    core::MeshFrame mesh;
    for (;;) {
        auto p = pairs.pop(milliseconds(50));
        if (!p) {
            if (pairs.closed_and_empty())
                break;
            if (publisher)
                publisher->poll_announce(clock.now_ns());
            continue;
        }
        const int64_t capture_ns = p->left.timestamp_ns() + int64_t(p->left.exposure_us()) * 500;
        const int64_t trigger_ns = p->trigger_ns;
        const uint64_t trigger_seq = p->trigger_seq;
        if (writer) {
            RecordItem r;
            r.meta.trigger_seq = p->trigger_seq;
            r.meta.trigger_ns = p->trigger_ns;
            r.meta.left_ts_ns = p->left.timestamp_ns();
            r.meta.right_ts_ns = p->right.timestamp_ns();
            r.meta.left_seq = p->left.sequence();
            r.meta.right_seq = p->right.sequence();
            r.meta.exposure_us = p->left.exposure_us();
            r.left = p->left.image().clone();
            r.right = p->right.image().clone();
            const bool dropped = records.push(std::move(r));
            count([&](Health& x) { x.record_dropped += dropped; });
        }
        if (!tracker) {
            if (auto st = load_or_learn_rest(*p, tracker, index); !st) {
                spdlog::warn("rest pose: {} (trying the next frame)", st.error().message);
                count([](Health& x) { ++x.track_errors; });
                continue;
            }
        }
        const int64_t t0 = clock.now_ns();
        auto st = tracker->track(p->left.image(), p->right.image(), index++, capture_ns, mesh);
        const int64_t t1 = clock.now_ns();
        p.reset();  // the cameras get their buffers back before the send
        if (!st) {
            spdlog::warn("core: {}", st.error().message);
            count([](Health& x) { ++x.track_errors; });
            continue;
        }
        net::FrameMeta meta;
        Health snap;
        {
            std::lock_guard<std::mutex> lock(mu);
            snap = h;
        }
        meta.processing_latency_ns = t1 - capture_ns;
        meta.dropped_frames = uint32_t(snap.camera_drops + snap.pairs_dropped);
        meta.unpaired_frames = uint32_t(snap.unpaired);
        const bool sent = publisher->publish(mesh, meta);
        publisher->poll_announce(clock.now_ns());
        const int64_t t2 = clock.now_ns();
        if (sent)
            first_published = true;
        if (scene) {
            // After the send, off the latency: the truth of the prerendered frame this pulse
            // showed.
            const auto gt = scene->ground_truth(source->scene_time_ns(trigger_seq));
            if (!scoring)
                scoring = scorer.begin(mesh, gt).ok();
            else
                scorer.add(mesh, gt);
        }
        std::lock_guard<std::mutex> lock(mu);
        if (scoring) {
            const auto& sc = scorer.summary();
            h.scored_frames = sc.frames;
            h.state0_rmse_mm = sc.state[0].rmse_mm;
            h.coverage = sc.coverage();
            h.identity_errors = sc.identity_errors;
        }
        ++h.tracked;
        h.published += sent;
        h.publish_failures += !sent;
        h.vertices = uint32_t(mesh.pos_mm.size());
        h.latency_max_ns = std::max(h.latency_max_ns, t2 - trigger_ns);
        // Percentiles in steady state: the frames that queued behind the rest pose's learning
        // (the first second) are in latency_max_ns only.
        if (first_trigger_ns < 0)
            first_trigger_ns = trigger_ns;
        if (trigger_ns - first_trigger_ns < 1'000'000'000)
            continue;
        if (latency_ns.size() < kWindow) {
            latency_ns.push_back(t2 - trigger_ns);
            step_ns.push_back(t1 - t0);
        } else {
            latency_ns[sample_next] = t2 - trigger_ns;
            step_ns[sample_next] = t1 - t0;
            sample_next = (sample_next + 1) % kWindow;
        }
    }
    records.close();
}

void Pipeline::Impl::record_loop() {
    // PNG encoding is the heaviest work on the box and the least urgent: below the capture and
    // the core (Linux nice values are per thread), it takes what CPU they leave.
    if (::setpriority(PRIO_PROCESS, id_t(::syscall(SYS_gettid)), 10) != 0)
        spdlog::warn("recorder: could not lower its priority");
    for (;;) {
        auto r = records.pop(milliseconds(100));
        if (!r) {
            if (records.closed_and_empty())
                break;
            continue;
        }
        // Pairs the queue dropped leave no gap in the take's numbering; their trigger_seq does.
        r->meta.index = writer->frames_written();
        auto st = writer->write_frame(r->meta, r->left, r->right);
        count([&](Health& x) {
            x.recorded += bool(st);
            x.record_errors += !st;
        });
        if (!st)
            spdlog::error("recorder: {}", st.error().message);
    }
    if (auto st = writer->finish(); !st)
        spdlog::error("recorder: {}", st.error().message);
}

Pipeline::Pipeline(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pipeline::~Pipeline() {
    (void)stop();
}

Result<std::unique_ptr<Pipeline>> Pipeline::create(const DaemonConfig& config) {
    auto impl = std::make_unique<Impl>(config);
    impl->h.state = "starting";
    if (auto st = config.backend == Backend::sim ? impl->build_sim() : impl->build_hardware(); !st)
        return st.error();
    if (auto st = impl->open_outputs(); !st)
        return st.error();
    auto cap = hal::PairedCapture::create(*impl->rig, *impl->trigger,
                                          pairing_config(config.trigger.rate_hz));
    if (!cap)
        return cap.error();
    impl->capture = std::move(*cap);
    return std::unique_ptr<Pipeline>(new Pipeline(std::move(impl)));
}

Status Pipeline::start() {
    Impl& m = *impl_;
    if (m.started.exchange(true))
        return make_error(Errc::unavailable, "pipeline already started");
    m.core_thread = std::thread([&m] { m.core_loop(); });
    if (m.writer)
        m.record_thread = std::thread([&m] { m.record_loop(); });
    // Cameras first, then the trigger: an external-trigger camera waits for its first edge.
    Status st = m.sim ? m.sim->start(hal::sim::RunMode::live) : m.rig->start();
    if (st && !m.sim)
        st = m.trigger->start_pulses(
            hal::PulseTrain{m.cfg.trigger.rate_hz, m.cfg.cameras.exposure_us, m.cfg.max_frames});
    if (!st) {
        m.pairs.close();
        if (m.core_thread.joinable())
            m.core_thread.join();
        m.records.close();
        if (m.record_thread.joinable())
            m.record_thread.join();
        m.stopped = true;
        return st;
    }
    m.capture_thread = std::thread([&m] { m.capture_loop(); });
    return {};
}

Status Pipeline::stop() {
    Impl& m = *impl_;
    if (!m.started || m.stopped.exchange(true))
        return {};
    m.stop_requested = true;
    Status result;
    if (auto st = m.trigger->stop_pulses(); !st)
        result = st;
    if (m.capture_thread.joinable())
        m.capture_thread.join();
    if (m.core_thread.joinable())
        m.core_thread.join();
    if (m.record_thread.joinable())
        m.record_thread.join();
    if (auto st = m.sim ? m.sim->stop() : m.rig->stop(); !st && result)
        result = st;
    m.count([](Health& x) { x.state = "stopped"; });
    return result;
}

bool Pipeline::finished() const {
    return impl_->capture_done && impl_->pairs.closed_and_empty();
}

bool Pipeline::tracking() const {
    return impl_->first_published;
}

Health Pipeline::health() const {
    const Impl& m = *impl_;
    Health out;
    std::vector<int64_t> lat, step;
    {
        std::lock_guard<std::mutex> lock(m.mu);
        out = m.h;
        lat = m.latency_ns;
        step = m.step_ns;
    }
    {
        const auto l = m.rig->camera(0).counters(), r = m.rig->camera(1).counters();
        const auto t = m.trigger->counters();
        out.triggers = m.cfg.trigger.role == "master" ? t.pulses : t.edges;
        out.trigger_missed = t.missed_slots;
        out.frames_left = l.frames;
        out.frames_right = r.frames;
        out.camera_drops = l.dropped_no_buffer + l.dropped_other + l.missed_triggers +
                           r.dropped_no_buffer + r.dropped_other + r.missed_triggers;
        out.camera_restarts = l.restarts + r.restarts;
    }
    const auto pc = m.capture->counters();
    out.unpaired = pc.dropped_missing_left + pc.dropped_missing_right + pc.dropped_missing_both +
                   pc.unmatched_frames + pc.late;
    out.latency_p50_ns = pct(lat, 50);
    out.latency_p99_ns = pct(lat, 99);
    double sum = 0;
    for (int64_t s : step)
        sum += double(s);
    out.track_ms_mean = step.empty() ? 0 : sum / double(step.size()) / 1e6;
    return out;
}

std::string health_line(const Health& h) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%s: triggers %llu (missed %llu), frames %llu/%llu, camera drops %llu, restarts "
                  "%llu, paired "
                  "%llu, unpaired %llu, core drops %llu, tracked %llu (%u vertices, %.2f ms), "
                  "published %llu, send failures %llu, recorded %llu (dropped %llu), latency p50 "
                  "%.2f ms p99 %.2f ms max %.2f ms",
                  h.state.c_str(), (unsigned long long)h.triggers,
                  (unsigned long long)h.trigger_missed, (unsigned long long)h.frames_left,
                  (unsigned long long)h.frames_right, (unsigned long long)h.camera_drops,
                  (unsigned long long)h.camera_restarts, (unsigned long long)h.paired,
                  (unsigned long long)h.unpaired, (unsigned long long)h.pairs_dropped,
                  (unsigned long long)h.tracked, h.vertices, h.track_ms_mean,
                  (unsigned long long)h.published, (unsigned long long)h.publish_failures,
                  (unsigned long long)h.recorded, (unsigned long long)h.record_dropped,
                  double(h.latency_p50_ns) / 1e6, double(h.latency_p99_ns) / 1e6,
                  double(h.latency_max_ns) / 1e6);
    return buf;
}

}  // namespace skincap::firmware
