// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/pipeline.hpp"

#include <chrono>
#include <mutex>
#include <optional>
#include <thread>

#include <spdlog/spdlog.h>

#include "pipeline_stats.hpp"
#include "rest_capture.hpp"
#include "skincap/core/track/tracker.hpp"
#include "skincap/firmware/bounded_queue.hpp"
#include "skincap/firmware/take_name.hpp"
#include "skincap/hal/paired_capture.hpp"
#include "skincap/net/udp/udp_publisher.hpp"
#include "state_store.hpp"
#include "take_recorder.hpp"

namespace skincap::firmware {

using std::chrono::milliseconds;

struct Pipeline::Impl {
    const DaemonConfig cfg;  // declared first: the components borrow it
    std::unique_ptr<hal::Board> board;
    hal::Clock& clock;
    PipelineStats stats;
    StateStore store;
    TakeRecorder recorder;
    RestCapture rest;
    std::unique_ptr<hal::PairedCapture> capture;    // the capture thread's
    std::unique_ptr<net::MeshPublisher> publisher;  // the core thread's

    BoundedQueue<hal::StereoFrame> pairs;
    std::thread capture_thread, core_thread;
    std::atomic<bool> stop_requested{false}, capture_done{false}, started{false}, stopped{false};
    std::atomic<bool> first_published{false};

    std::mutex ops;     // one operation (rest, start, stop, destination) at a time
    std::mutex pub_mu;  // guards next_publisher
    std::unique_ptr<net::MeshPublisher> next_publisher;  // set_stream_destination -> core thread

    Impl(const DaemonConfig& c, std::unique_ptr<hal::Board> b,
         std::filesystem::file_time_type started_at)
        : cfg(c),
          board(std::move(b)),
          clock(board->clock()),
          store(cfg, started_at),
          recorder(cfg, board->calibration(), board->fabric()),
          rest(cfg, clock, board->calibration(), board->fabric(), store),
          pairs(c.queues.pairs) {}

    Result<std::unique_ptr<net::MeshPublisher>> open_publisher(const std::string& destination);
    void capture_loop();
    void push_pairs();
    void core_loop();
    void track(std::optional<hal::StereoFrame>& p, core::Tracker& tracker, uint64_t index,
               core::MeshFrame& mesh);
};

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

void Pipeline::Impl::push_pairs() {
    while (auto p = capture->pop_pair())
        stats.paired(pairs.push(std::move(*p)));
    // The pairer belongs to this thread: health() reads this copy.
    stats.set_pairing(capture->counters());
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
        if (board->train_finished()) {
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

void Pipeline::Impl::core_loop() {
    std::unique_ptr<core::Tracker> tracker;
    uint64_t index = 0;
    core::MeshFrame mesh;
    if (auto r = store.resume(board->calibration())) {
        tracker = std::move(r->tracker);
        index = r->next_index;
        rest.loaded(r->vertices, r->mu_mm, r->sigma_mm, r->from_snapshot);
    }
    if (!tracker && cfg.rest.learn_at_start)
        rest.learn_at_start();
    const int64_t period_ns = int64_t(1e9 / cfg.trigger.rate_hz);
    int64_t ready_ns = -1;  // when the tracker last became ready after a (slow) rest capture
    for (;;) {
        {
            std::lock_guard<std::mutex> lock(pub_mu);
            if (next_publisher)
                publisher = std::move(next_publisher);
        }
        auto p = pairs.pop(milliseconds(50));
        if (!p) {
            if (pairs.closed_and_empty())
                break;
            const int64_t now = clock.now_ns();
            publisher->poll_announce(now);
            rest.check_deadline(now);  // an asked capture with no frames at all still ends
            continue;
        }
        recorder.offer(*p);
        bool rest_pair = false;
        if (auto fresh = rest.try_pair(*p)) {
            tracker = std::move(fresh);
            rest_pair = true;
            index = 0;
            ready_ns = clock.now_ns();
        }
        // No rest model; or a pair that queued while the rest pose was learned (stale: tracking
        // starts with the live frames, and the latency stays a frame's).
        if (!tracker || (!rest_pair && ready_ns >= 0 && p->trigger_ns + period_ns < ready_ns)) {
            stats.untracked();
            continue;
        }
        track(p, *tracker, index++, mesh);
    }
    store.close(tracker.get());
    recorder.close();
    rest.stopped();
}

// Tracks pair p (released before the send), publishes the mesh and counts it.
void Pipeline::Impl::track(std::optional<hal::StereoFrame>& p, core::Tracker& tracker,
                           uint64_t index, core::MeshFrame& mesh) {
    const int64_t capture_ns = p->left.timestamp_ns() + int64_t(p->left.exposure_us()) * 500;
    const int64_t trigger_ns = p->trigger_ns;
    const uint64_t trigger_seq = p->trigger_seq;
    const int64_t t0 = clock.now_ns();
    auto st = tracker.track(p->left.image(), p->right.image(), index, capture_ns, mesh);
    const int64_t t1 = clock.now_ns();
    p.reset();  // the cameras get their buffers back before the send
    if (!st) {
        spdlog::warn("core: {}", st.error().message);
        stats.track_error();
        return;
    }
    net::FrameHealth meta;
    meta.processing_latency_ns = t1 - capture_ns;
    const auto l = board->cameras().camera(0).counters(), r = board->cameras().camera(1).counters();
    uint64_t pairs_dropped = 0, unpaired = 0;
    stats.drops(pairs_dropped, unpaired);
    meta.dropped_frames =
        uint32_t(l.dropped_no_buffer + l.dropped_other + l.missed_triggers + r.dropped_no_buffer +
                 r.dropped_other + r.missed_triggers + pairs_dropped);
    meta.unpaired_frames = uint32_t(unpaired);
    // Slots the trigger woke too late for (skipped): the wire's late trigger edges.
    meta.late_triggers = uint32_t(board->trigger().counters().missed_slots);
    const bool stream = recorder.streaming();
    const bool sent = stream && publisher->publish(mesh, meta);
    publisher->poll_announce(clock.now_ns());
    const int64_t t2 = clock.now_ns();
    if (sent)
        first_published = true;
    board->on_published(mesh, trigger_seq);  // after the send: scoring waits, the stream not
    store.maybe_save(t2, tracker);
    PipelineStats::Tracked t;
    t.step_ns = t1 - t0;
    t.latency_ns = t2 - trigger_ns;
    t.capture_after_trigger_ns = capture_ns - trigger_ns;
    t.streamed = stream;
    t.sent = sent;
    t.vertices = uint32_t(mesh.pos_mm.size());
    t.measured = mesh.report.state_counts[0] + mesh.report.state_counts[1];
    stats.tracked(t);
}

Pipeline::Pipeline(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pipeline::~Pipeline() {
    (void)stop();
}

Result<std::unique_ptr<Pipeline>> Pipeline::create(const DaemonConfig& config,
                                                   std::unique_ptr<hal::Board> board,
                                                   std::filesystem::file_time_type started_at) {
    if (!board)
        return make_error(Errc::invalid_argument, "pipeline: no board");
    auto impl = std::make_unique<Impl>(config, std::move(board), started_at);
    if (auto st = impl->store.open(); !st)
        return st.error();
    auto pub = impl->open_publisher(config.stream.destination);
    if (!pub)
        return pub.error();
    impl->publisher = std::move(*pub);
    impl->stats.set_destination(config.stream.destination);
    if (auto st = impl->recorder.open(); !st)
        return st.error();
    auto cap = hal::PairedCapture::create(
        impl->board->cameras(), impl->board->trigger(),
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
    m.store.start();
    m.recorder.start();
    if (m.cfg.record_at_start) {
        if (auto st = start_take(m.cfg.stream.box_name + "-" + utc_stamp(), true, true); !st) {
            (void)stop();
            return st;
        }
    }
    // Cameras first, then the trigger (the board's order).
    if (auto st = m.board->start(); !st) {
        m.pairs.close();
        if (m.core_thread.joinable())
            m.core_thread.join();
        m.store.join();
        m.recorder.join();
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
    if (auto st = m.board->trigger().stop_pulses(); !st)
        result = st;
    for (auto* t : {&m.capture_thread, &m.core_thread})
        if (t->joinable())
            t->join();
    m.recorder.join();
    m.store.join();
    // The recorder has written every pair it was given: the take is whole.
    if (auto st = m.recorder.finish(); !st && result)
        result = st;
    if (auto st = m.board->stop(); !st && result)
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
    if (const auto take = m.recorder.take(); !take.name.empty())
        return make_error(Errc::unavailable, "take '" + take.name +
                                                 "' is running: stop it before capturing a new "
                                                 "rest pose");
    return m.rest.request(countdown_ns);
}

Status Pipeline::start_take(const std::string& name, bool record, bool stream) {
    Impl& m = *impl_;
    if (auto st = TakeRecorder::check(name, record, stream); !st)
        return st;
    std::lock_guard<std::mutex> op(m.ops);
    if (m.stopped)
        return make_error(Errc::unavailable, "the capture is not running");
    return m.recorder.start_take(name, record, stream);
}

Status Pipeline::stop_take() {
    Impl& m = *impl_;
    std::lock_guard<std::mutex> op(m.ops);
    return m.recorder.stop_take();
}

Status Pipeline::set_stream_destination(const std::string& destination) {
    Impl& m = *impl_;
    std::lock_guard<std::mutex> op(m.ops);
    auto pub = m.open_publisher(destination);
    if (!pub)
        return pub.error();
    {
        std::lock_guard<std::mutex> lock(m.pub_mu);
        m.next_publisher = std::move(*pub);
    }
    m.stats.set_destination(destination);
    spdlog::info("streaming to {}", destination);
    return {};
}

Health Pipeline::health() const {
    const Impl& m = *impl_;
    Health out;
    m.stats.fill(out);
    const auto take = m.recorder.take();
    out.take = take.name;
    out.take_record = take.record;
    out.take_stream = take.stream;
    out.record = m.recorder.health();
    out.rest = m.rest.health();
    out.rest.state_saves = m.store.saves();
    out.rest.state_save_errors = m.store.save_errors();
    if (const auto s = m.board->score()) {
        out.score.frames = s->frames;
        out.score.state0_rmse_mm = s->state0_rmse_mm;
        out.score.coverage = s->coverage;
        out.score.identity_errors = s->identity_errors;
    }
    auto& rig = m.board->cameras();
    const auto l = rig.camera(0).counters(), r = rig.camera(1).counters();
    const auto t = m.board->trigger().counters();
    out.capture.triggers = m.cfg.trigger.role == TriggerRole::master ? t.pulses : t.edges;
    out.capture.trigger_missed = t.missed_slots;
    out.capture.frames_left = l.frames;
    out.capture.frames_right = r.frames;
    out.capture.camera_drops = l.dropped_no_buffer + l.dropped_other + l.missed_triggers +
                               r.dropped_no_buffer + r.dropped_other + r.missed_triggers;
    out.capture.camera_restarts = l.restarts + r.restarts;
    out.stream.streaming = m.recorder.streaming();
    if (!m.started)
        out.mode = Mode::starting;
    else if (m.stopped || m.capture_done)
        out.mode = Mode::stopped;
    else if (m.rest.active())
        out.mode = Mode::waiting_rest;
    else if (!out.take.empty())
        out.mode = Mode::recording;
    else if (out.rest.vertices > 0)
        out.mode = Mode::tracking;
    else
        out.mode = Mode::idle;
    out.state = mode_name(out.mode);
    return out;
}

}  // namespace skincap::firmware
