#include "skincap/firmware/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <pthread.h>
#include <sched.h>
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
#include "skincap/firmware/take_name.hpp"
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

constexpr size_t kWindow = 1000;  // latency / step-time samples kept
constexpr const char* kRestFile = "rest_model.yml";
constexpr const char* kTrackerFile = "tracker_state.yml";

// What the recorder writes: the pair's images copied (the camera's buffers go back at once), and
// the take it belongs to (pairs still queued when a take ends are not written into the next).
struct RecordItem {
    uint64_t take_gen = 0;
    core::FrameMeta meta;
    cv::Mat left, right;
};

// A rest pose capture in progress. id 0: the one at start (rest.at_start: learn), which tries
// until a pair shows the fabric.
struct RestRequest {
    bool active = false;
    uint64_t id = 0;
    int64_t not_before_ns = 0;        // pairs triggered earlier are not used [ns, clock]
    int64_t deadline_ns = INT64_MAX;  // fails when nothing was learned by then
    uint64_t tries = 0;
    std::string last_error;
    core::RestFailure last_failure = core::RestFailure::unknown;
};

double mean(const std::vector<int64_t>& v) {
    double sum = 0;
    for (int64_t x : v)
        sum += double(x);
    return v.empty() ? 0 : sum / double(v.size());
}

int64_t pct(std::vector<int64_t> v, double p) {
    if (v.empty())
        return 0;
    const size_t k = std::min(v.size() - 1, size_t(p / 100.0 * double(v.size())));
    std::nth_element(v.begin(), v.begin() + long(k), v.end());
    return v[k];
}

// The kind of a core rest-model error (core::RestFailure) in the technician's terms.
std::string rest_reason(core::RestFailure kind) {
    switch (kind) {
        case core::RestFailure::registration_ambiguous:
            return "stereo registration ambiguous";
        case core::RestFailure::too_few_corners:
            return "too few corners";
        case core::RestFailure::no_fabric:
            return "no fabric seen";
        case core::RestFailure::registration_failed:
        case core::RestFailure::unknown:
            break;
    }
    return "stereo registration failed";
}

void lower_priority(const char* who) {
    // This thread takes only the CPU capture and core leave. SCHED_IDLE: any normal thread that
    // wakes preempts it at once (a niced thread still holds a core for a scheduler slice, which
    // showed in the core's latency). Per thread on Linux; nice is the fallback.
    sched_param none{};
    if (::pthread_setschedparam(::pthread_self(), SCHED_IDLE, &none) == 0)
        return;
    if (::setpriority(PRIO_PROCESS, id_t(::syscall(SYS_gettid)), 10) != 0)
        spdlog::warn("{}: could not lower its priority", who);
}

}  // namespace

const char* mode_name(Mode m) {
    switch (m) {
        case Mode::starting:
            return "starting";
        case Mode::idle:
            return "idle";
        case Mode::waiting_rest:
            return "waiting for rest pose";
        case Mode::tracking:
            return "tracking";
        case Mode::recording:
            return "recording";
        case Mode::stopped:
            return "stopped";
    }
    return "?";
}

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
    std::unique_ptr<net::MeshPublisher> publisher;  // the core thread's

    BoundedQueue<hal::StereoFrame> pairs{4};
    BoundedQueue<RecordItem> records{16};
    BoundedQueue<core::TrackerSnapshot> snapshots{1};  // to the state writer; the newest wins
    std::thread capture_thread, core_thread, record_thread, persist_thread;
    std::atomic<bool> stop_requested{false}, capture_done{false}, started{false}, stopped{false};
    std::atomic<bool> first_published{false};

    // Sim only: every frame scored against the scene's ground truth at the instant it shows.
    core::Scorer scorer;
    bool scoring = false;

    mutable std::mutex mu;  // guards everything below up to the take's writer
    Health h;
    core::PairingCounters pairing;  // the capture thread's, copied after each poll
    std::vector<int64_t> latency_ns, step_ns;
    double capture_after_trigger_sum_ns = 0;  // over the tracked pairs
    size_t sample_next = 0;
    RestRequest rest_req;
    uint64_t rest_next_id = 1, rest_done_id = 0;
    RestOutcome rest_done;
    std::condition_variable rest_cv;
    std::unique_ptr<net::MeshPublisher> next_publisher;  // set_stream_destination -> core thread
    uint64_t take_gen = 0;

    std::mutex ops;      // one operation (rest, start, stop, destination) at a time
    std::mutex take_mu;  // the take's writer: the recorder writes under it, stop_take finishes it
    std::unique_ptr<core::TakeWriter> writer;
    std::atomic<bool> recording{false}, streaming{true}, recorder_busy{false};
    std::atomic<uint64_t> record_gen{0};
    std::mutex drain_mu;  // the recorder's progress, waited on by stop_take
    std::condition_variable drain_cv;
    void recorder_idle() {
        {
            std::lock_guard<std::mutex> lock(drain_mu);
            recorder_busy = false;
        }
        drain_cv.notify_all();
    }

    // The tracker snapshot's age is its age when the daemon started, not after the sim's
    // prerendering (seconds the actor did not move in).
    const fs::file_time_type created_at = fs::file_time_type::clock::now();

    explicit Impl(const DaemonConfig& c)
        : cfg(c), pairs(c.queues.pairs), records(c.queues.record) {}

    Status build_sim();
    Status build_hardware();
    Status open_outputs();
    Result<std::unique_ptr<net::MeshPublisher>> open_publisher(const std::string& destination);
    void capture_loop();
    void push_pairs();
    void core_loop();
    void record_loop();
    void persist_loop();
    void resume(std::unique_ptr<core::Tracker>& tracker, uint64_t& next_index);
    bool try_rest(const hal::StereoFrame& p, std::unique_ptr<core::Tracker>& tracker);
    void finish_rest(uint64_t id, RestOutcome o);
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
        cam->latency_ns = hal::kTriggerToTimestampNs;
        cam->readout_ns = int64_t(cfg.sim.readout_us) * 1000;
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
    (cfg.trigger.role == TriggerRole::master ? tc.output_line : tc.input_line) =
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

Result<std::unique_ptr<net::MeshPublisher>> Pipeline::Impl::open_publisher(
    const std::string& destination) {
    net::MeshPublisherOptions po;
    po.transport.destination = destination;
    po.transport.interface_address = cfg.stream.interface_address;
    po.encoder.keyframe_interval = cfg.stream.keyframe_interval;
    po.box_name = cfg.stream.box_name;
    po.frame_rate_mhz = uint32_t(cfg.trigger.rate_hz * 1000.0 + 0.5);
    auto pub = net::MeshPublisher::open(po, [this] { return clock.now_ns(); });
    if (!pub)
        return make_error(pub.error().code,
                          "stream destination " + destination + ": " + pub.error().message);
    return std::move(*pub);
}

Status Pipeline::Impl::open_outputs() {
    std::error_code ec;
    fs::create_directories(cfg.state_dir, ec);
    if (ec)
        return make_error(Errc::io_error, "state_dir " + cfg.state_dir.string() +
                                              ": cannot create: " + ec.message());
    auto pub = open_publisher(cfg.stream.destination);
    if (!pub)
        return pub.error();
    publisher = std::move(*pub);
    h.stream_destination = cfg.stream.destination;
    if (!cfg.record_dir.empty()) {
        fs::create_directories(cfg.record_dir, ec);
        if (ec)
            return make_error(Errc::io_error, "record_dir " + cfg.record_dir.string() +
                                                  ": cannot create: " + ec.message());
    }
    return {};
}

void Pipeline::Impl::push_pairs() {
    while (auto p = capture->pop_pair()) {
        const bool dropped = pairs.push(std::move(*p));
        count([&](Health& x) {
            ++x.paired;
            x.pairs_dropped += dropped;
        });
    }
    // The pairer belongs to this thread: health() reads this copy.
    std::lock_guard<std::mutex> lock(mu);
    pairing = capture->counters();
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
        push_pairs();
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
                push_pairs();
            }
            (void)capture->poll(0);
            capture->flush();
            push_pairs();
            break;
        }
    }
    capture_done = true;
    pairs.close();
}

// At start: the rest model and, if recent, the tracker's snapshot from state_dir.
void Pipeline::Impl::resume(std::unique_ptr<core::Tracker>& tracker, uint64_t& next_index) {
    const fs::path rest_file = cfg.state_dir / kRestFile;
    if (!fs::exists(rest_file))
        return;
    auto rest = core::RestModel::load(rest_file);
    if (!rest) {
        spdlog::warn("{}; a new rest pose is needed", rest.error().message);
        return;
    }
    auto t = core::Tracker::create(*rest, calib, {});
    if (!t) {
        spdlog::warn("{}: {}; a new rest pose is needed", rest_file.string(), t.error().message);
        return;
    }
    tracker = std::move(*t);
    // A tracker resumed from the rest model starts from the rest positions as its previous
    // frame: its first frame is not the rest pose (frame 0).
    next_index = 1;
    bool from_snapshot = false;
    const fs::path snap_file = cfg.state_dir / kTrackerFile;
    std::error_code ec;
    const auto written = fs::last_write_time(snap_file, ec);
    if (!ec) {
        const auto age = created_at - written;
        const double age_s = std::chrono::duration<double>(age).count();
        if (age_s > double(cfg.tracking_state.resume_max_age_s)) {
            spdlog::info(
                "{} was {:.0f} s old at start (tracking_state.resume_max_age_s {}): tracking "
                "starts from the rest model",
                snap_file.string(), age_s, cfg.tracking_state.resume_max_age_s);
        } else if (auto snap = core::load_tracker_snapshot(snap_file); !snap) {
            spdlog::warn("{}; tracking starts from the rest model", snap.error().message);
        } else if (auto st = tracker->restore(*snap); !st) {
            spdlog::warn("{}: {}; tracking starts from the rest model", snap_file.string(),
                         st.error().message);
        } else {
            next_index = snap->frames;
            from_snapshot = true;
            spdlog::info("tracking resumed from {} ({:.1f} s old at start, {} vertices, frame {})",
                         snap_file.string(), age_s, snap->vertex_count(), snap->frames);
        }
    }
    spdlog::info("rest model loaded from {} ({} corners, mu {:.3f} mm, sigma {:.3f} mm)",
                 rest_file.string(), rest->topology->vertex_count(), rest->mu_mm, rest->sigma_mm);
    count([&](Health& x) {
        x.rest_from_state = true;
        x.tracking_from_state = from_snapshot;
        x.rest_vertices = uint32_t(rest->topology->vertex_count());
        x.rest_mu_mm = rest->mu_mm;
        x.rest_sigma_mm = rest->sigma_mm;
    });
}

void Pipeline::Impl::finish_rest(uint64_t id, RestOutcome o) {
    std::lock_guard<std::mutex> lock(mu);
    rest_req.active = false;
    rest_done_id = id;
    ++h.rest_attempts;
    h.rest_failures += !o.ok;
    if (o.ok) {
        h.rest_vertices = o.vertices;
        h.rest_mu_mm = o.mu_mm;
        h.rest_sigma_mm = o.sigma_mm;
        h.rest_from_state = false;
        h.tracking_from_state = false;
    }
    rest_done = std::move(o);
    rest_cv.notify_all();
}

// One attempt of the rest request on pair p. True when a new tracker was made from it (p is then
// its frame 0, the rest pose).
bool Pipeline::Impl::try_rest(const hal::StereoFrame& p, std::unique_ptr<core::Tracker>& tracker) {
    RestRequest req;
    {
        std::lock_guard<std::mutex> lock(mu);
        req = rest_req;
    }
    if (!req.active || p.trigger_ns < req.not_before_ns)
        return false;
    auto r = core::rest_model_from_images(p.left.image(), p.right.image(), calib, fabric.square_mm,
                                          {}, {});
    std::unique_ptr<core::Tracker> fresh;
    std::string error;
    core::RestFailure failure = core::RestFailure::unknown;
    if (r) {
        auto t = core::Tracker::create(*r, calib, {});
        if (t)
            fresh = std::move(*t);
        else
            error = t.error().message;
    } else {
        error = r.error().message;
        failure = core::rest_failure(r.error());
    }
    const int64_t now = clock.now_ns();
    if (!fresh) {
        bool give_up = false;
        {
            std::lock_guard<std::mutex> lock(mu);
            ++rest_req.tries;
            rest_req.last_error = error;
            rest_req.last_failure = failure;
            give_up = now >= rest_req.deadline_ns;
        }
        if (give_up) {
            RestOutcome o;
            o.reason = rest_reason(failure);
            o.message = error;
            spdlog::warn("rest pose: {} ({})", o.reason, error);
            finish_rest(req.id, std::move(o));
        } else if (req.id == 0 && req.tries % 60 == 0) {
            spdlog::info("waiting for the rest pose: {}", error);
        }
        return false;
    }
    const fs::path file = cfg.state_dir / kRestFile;
    if (auto st = r->save(file); !st)
        spdlog::warn("rest model not persisted: {}", st.error().message);
    // The old tracker's state describes the old rest model.
    std::error_code ec;
    fs::remove(cfg.state_dir / kTrackerFile, ec);
    RestOutcome o;
    o.ok = true;
    o.vertices = uint32_t(r->topology->vertex_count());
    cv::Point2i lo(INT32_MAX, INT32_MAX), hi(INT32_MIN, INT32_MIN);
    for (const auto& uv : r->topology->grid_uv) {
        lo = {std::min(lo.x, uv.x), std::min(lo.y, uv.y)};
        hi = {std::max(hi.x, uv.x), std::max(hi.y, uv.y)};
    }
    o.cols = uint32_t(hi.x - lo.x + 1);
    o.rows = uint32_t(hi.y - lo.y + 1);
    o.mu_mm = r->mu_mm;
    o.sigma_mm = r->sigma_mm;
    spdlog::info(
        "rest model learned and saved to {} ({} corners, {} x {} grid, mu {:.3f} mm, "
        "sigma {:.3f} mm)",
        file.string(), o.vertices, o.cols, o.rows, o.mu_mm, o.sigma_mm);
    tracker = std::move(fresh);
    finish_rest(req.id, std::move(o));
    return true;
}

void Pipeline::Impl::core_loop() {
    std::unique_ptr<core::Tracker> tracker;
    uint64_t index = 0;
    core::MeshFrame mesh;
    resume(tracker, index);
    if (!tracker && cfg.rest.learn_at_start) {
        std::lock_guard<std::mutex> lock(mu);
        rest_req = RestRequest{};
        rest_req.active = true;
    }
    const int64_t period_ns = int64_t(1e9 / cfg.trigger.rate_hz);
    const int64_t save_period_ns = int64_t(cfg.tracking_state.save_period_ms) * 1'000'000;
    int64_t ready_ns = -1;  // when the tracker last became ready after a (slow) rest capture
    int64_t next_save_ns = 0;
    for (;;) {
        {
            std::lock_guard<std::mutex> lock(mu);
            if (next_publisher)
                publisher = std::move(next_publisher);
        }
        auto p = pairs.pop(milliseconds(50));
        const int64_t now = clock.now_ns();
        if (!p) {
            if (pairs.closed_and_empty())
                break;
            publisher->poll_announce(now);
            // An asked rest capture with no frames at all still ends at its deadline.
            std::unique_lock<std::mutex> lock(mu);
            if (rest_req.active && rest_req.id != 0 && now >= rest_req.deadline_ns) {
                RestOutcome o;
                o.reason = rest_req.tries ? rest_reason(rest_req.last_failure) : "no frames";
                o.message = rest_req.tries ? rest_req.last_error : "no pair was captured";
                const uint64_t id = rest_req.id;
                lock.unlock();
                finish_rest(id, std::move(o));
            }
            continue;
        }
        const int64_t capture_ns = p->left.timestamp_ns() + int64_t(p->left.exposure_us()) * 500;
        const int64_t trigger_ns = p->trigger_ns;
        const uint64_t trigger_seq = p->trigger_seq;
        if (recording) {
            RecordItem r;
            r.take_gen = record_gen;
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
        bool rest_pair = false;
        if (try_rest(*p, tracker)) {
            rest_pair = true;
            index = 0;
            ready_ns = clock.now_ns();
        }
        // No rest model; or a pair that queued while the rest pose was learned (stale: tracking
        // starts with the live frames, and the latency stays a frame's).
        if (!tracker || (!rest_pair && ready_ns >= 0 && trigger_ns + period_ns < ready_ns)) {
            count([](Health& x) { ++x.untracked; });
            continue;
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
        meta.processing_latency_ns = t1 - capture_ns;
        {
            const auto l = rig->camera(0).counters(), r = rig->camera(1).counters();
            std::lock_guard<std::mutex> lock(mu);
            meta.dropped_frames = uint32_t(l.dropped_no_buffer + l.dropped_other +
                                           l.missed_triggers + r.dropped_no_buffer +
                                           r.dropped_other + r.missed_triggers + h.pairs_dropped);
            meta.unpaired_frames =
                uint32_t(pairing.dropped_missing_left + pairing.dropped_missing_right +
                         pairing.dropped_missing_both + pairing.unmatched_frames + pairing.late);
        }
        // Slots the trigger woke too late for (skipped): the wire's late trigger edges.
        meta.late_triggers = uint32_t(trigger->counters().missed_slots);
        const bool stream = streaming;
        const bool sent = stream && publisher->publish(mesh, meta);
        publisher->poll_announce(clock.now_ns());
        const int64_t t2 = clock.now_ns();
        if (sent)
            first_published = true;
        if (scene) {
            // After the send; the truth of the frame this pulse showed was computed with it
            // ahead of time (live it costs ~7 ms here, and the next pair would wait for it).
            const auto& gt = source->ground_truth(trigger_seq);
            if (!scoring)
                scoring = scorer.begin(mesh, gt).ok();
            else
                scorer.add(mesh, gt);
        }
        if (save_period_ns > 0 && t2 >= next_save_ns) {
            next_save_ns = t2 + save_period_ns;
            snapshots.push(tracker->snapshot());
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
        capture_after_trigger_sum_ns += double(capture_ns - trigger_ns);
        h.published += sent;
        h.publish_failures += stream && !sent;
        h.unstreamed += !stream;
        h.vertices = uint32_t(mesh.pos_mm.size());
        h.latency_max_ns = std::max(h.latency_max_ns, t2 - trigger_ns);
        if (latency_ns.size() < kWindow) {
            latency_ns.push_back(t2 - trigger_ns);
            step_ns.push_back(t1 - t0);
        } else {
            latency_ns[sample_next] = t2 - trigger_ns;
            step_ns[sample_next] = t1 - t0;
            sample_next = (sample_next + 1) % kWindow;
        }
    }
    // The last state, for a restart that comes soon.
    if (tracker && cfg.tracking_state.save_period_ms > 0)
        snapshots.push(tracker->snapshot());
    snapshots.close();
    records.close();
    std::unique_lock<std::mutex> lock(mu);
    if (rest_req.active) {
        const uint64_t id = rest_req.id;
        lock.unlock();
        RestOutcome o;
        o.reason = "stopped";
        o.message = "the capture stopped";
        finish_rest(id, std::move(o));
    }
}

void Pipeline::Impl::record_loop() {
    // Image encoding is the heaviest work on the box and the least urgent.
    lower_priority("recorder");
    for (;;) {
        auto r = records.pop(milliseconds(100));
        if (!r) {
            if (records.closed_and_empty())
                break;
            continue;
        }
        recorder_busy = true;
        std::lock_guard<std::mutex> lock(take_mu);
        if (!writer || r->take_gen != record_gen) {
            // Queued before its take ended.
            recorder_idle();
            count([](Health& x) { ++x.record_dropped; });
            continue;
        }
        // Pairs the queue dropped leave no gap in the take's numbering; their trigger_seq does.
        r->meta.index = writer->frames_written();
        auto st = writer->write_frame(r->meta, r->left, r->right);
        recorder_idle();
        count([&](Health& x) {
            x.recorded += bool(st);
            x.record_errors += !st;
        });
        if (!st)
            spdlog::error("recorder: {}", st.error().message);
    }
}

void Pipeline::Impl::persist_loop() {
    lower_priority("state writer");
    const fs::path file = cfg.state_dir / kTrackerFile;
    for (;;) {
        auto s = snapshots.pop(milliseconds(200));
        if (!s) {
            if (snapshots.closed_and_empty())
                break;
            continue;
        }
        auto st = core::save_tracker_snapshot(file, *s);
        count([&](Health& x) {
            x.state_saves += bool(st);
            x.state_save_errors += !st;
        });
        if (!st)
            spdlog::warn("tracking state not saved: {}", st.error().message);
    }
}

Pipeline::Pipeline(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pipeline::~Pipeline() {
    (void)stop();
}

Result<std::unique_ptr<Pipeline>> Pipeline::create(const DaemonConfig& config) {
    auto impl = std::make_unique<Impl>(config);
    if (auto st = config.backend == Backend::sim ? impl->build_sim() : impl->build_hardware(); !st)
        return st.error();
    if (auto st = impl->open_outputs(); !st)
        return st.error();
    auto cap = hal::PairedCapture::create(
        *impl->rig, *impl->trigger,
        hal::live_pairing_config(config.trigger.rate_hz, hal::PairingMode::immediate));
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
    m.persist_thread = std::thread([&m] { m.persist_loop(); });
    if (!m.cfg.record_dir.empty())
        m.record_thread = std::thread([&m] { m.record_loop(); });
    if (m.cfg.record_at_start) {
        if (auto st = start_take(m.cfg.stream.box_name + "-" + utc_stamp(), true, true); !st) {
            (void)stop();
            return st;
        }
    }
    // Cameras first, then the trigger: an external-trigger camera waits for its first edge.
    Status st = m.sim ? m.sim->start(hal::sim::RunMode::live) : m.rig->start();
    if (st && !m.sim)
        st = m.trigger->start_pulses(
            hal::PulseTrain{m.cfg.trigger.rate_hz, m.cfg.cameras.exposure_us, m.cfg.max_frames});
    if (!st) {
        m.pairs.close();
        for (auto* t : {&m.core_thread, &m.persist_thread, &m.record_thread})
            if (t->joinable())
                t->join();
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
    if (m.persist_thread.joinable())
        m.persist_thread.join();
    {
        // The recorder has written every pair it was given: the take is whole.
        std::lock_guard<std::mutex> lock(m.take_mu);
        if (m.writer) {
            if (auto st = m.writer->finish(); !st) {
                spdlog::error("recorder: {}", st.error().message);
                if (result)
                    result = st;
            }
            m.writer.reset();
        }
    }
    if (auto st = m.sim ? m.sim->stop() : m.rig->stop(); !st && result)
        result = st;
    return result;
}

bool Pipeline::finished() const {
    return impl_->capture_done && impl_->pairs.closed_and_empty();
}

bool Pipeline::tracking() const {
    return impl_->first_published;
}

Result<RestOutcome> Pipeline::capture_rest(int64_t countdown_ns) {
    Impl& m = *impl_;
    std::lock_guard<std::mutex> op(m.ops);
    if (!m.started || m.stopped || m.capture_done)
        return make_error(Errc::unavailable, "the capture is not running");
    std::unique_lock<std::mutex> lock(m.mu);
    if (!m.h.take.empty())
        return make_error(Errc::unavailable, "take '" + m.h.take +
                                                 "' is running: stop it before capturing a new "
                                                 "rest pose");
    const int64_t now = m.clock.now_ns();
    const int64_t attempt_ns = int64_t(m.cfg.rest.attempt_ms) * 1'000'000;
    const uint64_t id = m.rest_next_id++;
    m.rest_req = RestRequest{};
    m.rest_req.active = true;
    m.rest_req.id = id;
    m.rest_req.not_before_ns = now + countdown_ns;
    m.rest_req.deadline_ns = now + countdown_ns + attempt_ns;
    spdlog::info("rest pose capture {} asked{}", id,
                 countdown_ns > 0
                     ? " (countdown " + std::to_string(countdown_ns / 1'000'000'000) + " s)"
                     : std::string());
    // The deadline is checked between pairs; one attempt on a slow machine may take a while.
    const auto limit =
        std::chrono::nanoseconds(countdown_ns + attempt_ns) + std::chrono::seconds(30);
    if (!m.rest_cv.wait_for(lock, limit, [&] { return m.rest_done_id == id; })) {
        m.rest_req.active = false;
        return make_error(Errc::timeout, "the rest pose capture did not finish");
    }
    return m.rest_done;
}

Status Pipeline::start_take(const std::string& name, bool record, bool stream) {
    Impl& m = *impl_;
    if (!valid_take_name(name))
        return make_error(
            Errc::invalid_argument,
            "take name '" + name + "': 1 to 64 of A-Z a-z 0-9 . _ -, not starting with . _ or -");
    if (!record && !stream)
        return make_error(Errc::invalid_argument, "a take records, streams or both");
    std::lock_guard<std::mutex> op(m.ops);
    if (m.stopped)
        return make_error(Errc::unavailable, "the capture is not running");
    {
        std::lock_guard<std::mutex> lock(m.mu);
        if (m.h.take == name && m.h.take_record == record && m.h.take_stream == stream)
            return {};  // already running: idempotent
        if (!m.h.take.empty())
            return make_error(Errc::unavailable,
                              "take '" + m.h.take + "' is running: stop it first");
    }
    std::unique_ptr<core::TakeWriter> w;
    if (record) {
        if (m.cfg.record_dir.empty())
            return make_error(Errc::unavailable,
                              "record_dir is not configured: this box cannot record takes");
        const fs::path dir = m.cfg.record_dir / name;
        std::error_code ec;
        if (fs::exists(dir, ec) || fs::exists(dir.string() + ".partial", ec))
            return make_error(Errc::unavailable,
                              "take '" + name + "' exists on the box (" + dir.string() + ")");
        core::TakeWriterOptions wo;
        wo.format = m.cfg.record_format == RecordFormat::pgm ? core::ImageFormat::pgm
                                                             : core::ImageFormat::png;
        auto made = core::TakeWriter::create(dir, m.calib, m.fabric, wo);
        if (!made)
            return make_error(made.error().code, "take '" + name + "': " + made.error().message);
        w = std::move(*made);
        spdlog::info("take '{}': recording the raw pairs to {}", name, dir.string());
    }
    {
        std::lock_guard<std::mutex> lock(m.take_mu);
        m.writer = std::move(w);
        ++m.record_gen;
    }
    m.recording = record;
    m.streaming = stream;
    std::lock_guard<std::mutex> lock(m.mu);
    m.h.take = name;
    m.h.take_record = record;
    m.h.take_stream = stream;
    spdlog::info("take '{}' started ({}{})", name, record ? "record" : "",
                 stream ? (record ? ", stream" : "stream") : "");
    return {};
}

Status Pipeline::stop_take() {
    Impl& m = *impl_;
    std::lock_guard<std::mutex> op(m.ops);
    std::string name;
    {
        std::lock_guard<std::mutex> lock(m.mu);
        if (m.h.take.empty())
            return {};  // none running: idempotent
        name = m.h.take;
    }
    m.recording = false;
    // What is queued for the recorder belongs to the take: let it be written (bounded).
    if (m.record_thread.joinable()) {
        std::unique_lock<std::mutex> lock(m.drain_mu);
        m.drain_cv.wait_for(lock, std::chrono::seconds(30),
                            [&] { return m.records.size() == 0 && !m.recorder_busy; });
    }
    Status result;
    uint64_t frames = 0;
    {
        std::lock_guard<std::mutex> lock(m.take_mu);
        ++m.record_gen;  // anything still queued is not this take's
        if (m.writer) {
            frames = m.writer->frames_written();
            result = m.writer->finish();
            m.writer.reset();
        }
    }
    m.streaming = true;  // between takes the box streams
    std::lock_guard<std::mutex> lock(m.mu);
    m.h.take.clear();
    m.h.take_record = m.h.take_stream = false;
    if (!result)
        return make_error(result.error().code,
                          "take '" + name + "' not finished: " + result.error().message);
    spdlog::info("take '{}' stopped ({} pairs recorded)", name, frames);
    return {};
}

Status Pipeline::set_stream_destination(const std::string& destination) {
    Impl& m = *impl_;
    std::lock_guard<std::mutex> op(m.ops);
    auto pub = m.open_publisher(destination);
    if (!pub)
        return pub.error();
    std::lock_guard<std::mutex> lock(m.mu);
    m.next_publisher = std::move(*pub);
    m.h.stream_destination = destination;
    spdlog::info("streaming to {}", destination);
    return {};
}

Health Pipeline::health() const {
    const Impl& m = *impl_;
    Health out;
    std::vector<int64_t> lat, step;
    core::PairingCounters pc;
    bool rest_active = false;
    {
        std::lock_guard<std::mutex> lock(m.mu);
        out = m.h;
        lat = m.latency_ns;
        step = m.step_ns;
        pc = m.pairing;
        rest_active = m.rest_req.active;
        out.trigger_to_capture_ns =
            m.h.tracked ? int64_t(m.capture_after_trigger_sum_ns / double(m.h.tracked)) : 0;
    }
    const auto l = m.rig->camera(0).counters(), r = m.rig->camera(1).counters();
    const auto t = m.trigger->counters();
    out.triggers = m.cfg.trigger.role == TriggerRole::master ? t.pulses : t.edges;
    out.trigger_missed = t.missed_slots;
    out.frames_left = l.frames;
    out.frames_right = r.frames;
    out.camera_drops = l.dropped_no_buffer + l.dropped_other + l.missed_triggers +
                       r.dropped_no_buffer + r.dropped_other + r.missed_triggers;
    out.camera_restarts = l.restarts + r.restarts;
    out.unpaired = pc.dropped_missing_left + pc.dropped_missing_right + pc.dropped_missing_both +
                   pc.unmatched_frames + pc.late;
    out.latency_p50_ns = pct(lat, 50);
    out.latency_p99_ns = pct(lat, 99);
    out.track_ms_mean = mean(step) / 1e6;
    out.latency_mean_ns = int64_t(mean(lat));
    out.streaming = m.streaming;
    if (!m.started)
        out.mode = Mode::starting;
    else if (m.stopped || m.capture_done)
        out.mode = Mode::stopped;
    else if (rest_active)
        out.mode = Mode::waiting_rest;
    else if (!out.take.empty())
        out.mode = Mode::recording;
    else if (out.rest_vertices > 0)
        out.mode = Mode::tracking;
    else
        out.mode = Mode::idle;
    out.state = mode_name(out.mode);
    return out;
}

std::string health_line(const Health& h) {
    char buf[640];
    std::snprintf(buf, sizeof buf,
                  "%s%s%s: triggers %llu (missed %llu), frames %llu/%llu, camera drops %llu, "
                  "restarts %llu, paired %llu, unpaired %llu, core drops %llu, untracked %llu, "
                  "tracked %llu (%u vertices, %.2f ms), published %llu, send failures %llu, "
                  "recorded %llu (dropped %llu), latency p50 %.2f ms p99 %.2f ms max %.2f ms",
                  h.state.c_str(), h.take.empty() ? "" : " ", h.take.c_str(),
                  (unsigned long long)h.triggers, (unsigned long long)h.trigger_missed,
                  (unsigned long long)h.frames_left, (unsigned long long)h.frames_right,
                  (unsigned long long)h.camera_drops, (unsigned long long)h.camera_restarts,
                  (unsigned long long)h.paired, (unsigned long long)h.unpaired,
                  (unsigned long long)h.pairs_dropped, (unsigned long long)h.untracked,
                  (unsigned long long)h.tracked, h.vertices, h.track_ms_mean,
                  (unsigned long long)h.published, (unsigned long long)h.publish_failures,
                  (unsigned long long)h.recorded, (unsigned long long)h.record_dropped,
                  double(h.latency_p50_ns) / 1e6, double(h.latency_p99_ns) / 1e6,
                  double(h.latency_max_ns) / 1e6);
    return buf;
}

}  // namespace skincap::firmware
