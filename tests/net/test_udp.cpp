// SPDX-License-Identifier: Apache-2.0
// The transport over real UDP sockets on 127.0.0.1: MeshPublisher -> a lossy relay in the test
// (seeded: drops, reordering, duplicates, truncation, bit flips, a foreign stream) -> UdpReceiver
// -> StreamReceiver. Every complete frame must equal the sent one within half a quantisation step,
// vertices of lost fragments must be state lost, nothing corrupted may come out, and the counters
// must add up. Plus: failed sends counted, multicast on lo, the stream recording (torn tails, a
// real SIGKILL), the clock offset estimator and address parsing.
//
// Deterministic: loopback delivers a datagram into the receiving socket's buffer within sendto(),
// the buffers hold every frame, and the relay's choices come from a seeded generator. Deadlines
// only bound waiting, never decide a result.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>

#include "../core/temp_dir.hpp"
#include "skincap/net/udp/clock_offset.hpp"
#include "skincap/net/udp/stream_receiver.hpp"
#include "skincap/net/udp/udp_endpoint.hpp"
#include "skincap/net/udp/udp_publisher.hpp"
#include "skincap/net/udp/udp_receiver.hpp"
#include "skincap/net/wire/stream_recording.hpp"

namespace {

using namespace skincap;
using namespace skincap::net;
namespace fs = std::filesystem;
using skincap::test::TempDir;

int64_t steady_ns() {
    return UdpReceiver::now_ns();
}

// A W x H grid, moving a little every frame; states 0..2 only (so a lost vertex is the receiver's).
std::vector<core::MeshFrame> make_frames(int count, int w = 24, int h = 16) {
    std::vector<cv::Point2i> uv;
    for (int u = 0; u < w; ++u)
        for (int v = 0; v < h; ++v)
            uv.emplace_back(u, v);
    auto topo = std::make_shared<const core::MeshTopology>(core::MeshTopology::from_grid(uv));
    std::vector<core::MeshFrame> frames(static_cast<size_t>(count));
    for (int i = 0; i < count; ++i) {
        auto& f = frames[size_t(i)];
        f.frame_index = uint64_t(i);
        f.capture_ns = 1'000'000'000 + int64_t(i) * 16'666'667;
        f.topology = topo;
        for (size_t k = 0; k < uv.size(); ++k) {
            const double u = uv[k].x, v = uv[k].y, t = i * 0.05;
            f.pos_mm.emplace_back(float(u * 20.0 + 3.0 * std::sin(t + v * 0.3) - 200.0),
                                  float(v * 20.0 + 2.0 * std::cos(t + u * 0.2) - 150.0),
                                  float(1000.0 + 15.0 * std::sin(t * 0.7 + u * 0.1 + v * 0.1)));
            f.state.push_back(core::VertexState((k + size_t(i)) % 3));
        }
        f.update_report();
    }
    return frames;
}

// What the relay did, to check the receiver's counters against.
struct RelayStats {
    uint64_t in = 0, forwarded = 0, dropped = 0, duplicated = 0, truncated = 0, flipped = 0,
             reordered = 0, foreign = 0;
    std::set<uint64_t> damaged_frames;  // frame ids with a datagram dropped, truncated or flipped
};

struct Impairment {
    int drop_pct = 0, dup_pct = 0, reorder_pct = 0, truncate_pct = 0, flip_pct = 0;
    int foreign_every = 0;  // a foreign stream's datagram after every N-th datagram (0: none)
};

// Receives from the publisher on one socket, impairs, sends to the receiver from another.
class Relay {
  public:
    Relay(const Impairment& imp, uint32_t seed, boost::asio::ip::udp::endpoint to)
        : imp_(imp), rng_(seed), out_(io_), to_(std::move(to)) {
        ReceiverOptions o;
        o.listen = "127.0.0.1:0";
        auto r = UdpReceiver::open(o);
        EXPECT_TRUE(r.ok()) << r.error().message;
        in_ = std::move(*r);
        out_.open(boost::asio::ip::udp::v4());
        EncoderConfig fc;
        fc.stream_id = 0xF0F0F0F0;
        fc.max_payload_bytes = 600;
        foreign_ = std::make_unique<Encoder>(std::move(*Encoder::create(fc)));
        foreign_frames_ = make_frames(1, 8, 8);
    }
    boost::asio::ip::udp::endpoint endpoint() const { return in_->local_endpoint(); }

    // Takes `expected` datagrams off the input socket (waiting up to 5 s for them) and forwards.
    void pump(uint64_t expected) {
        uint64_t got = 0;
        const int64_t deadline = steady_ns() + 5'000'000'000;
        while (got < expected && steady_ns() < deadline)
            got += in_->poll(100'000'000, [&](std::span<const uint8_t> d, int64_t) {
                handle(std::vector<uint8_t>(d.begin(), d.end()));
            });
        EXPECT_EQ(got, expected) << "relay: datagrams missing on loopback";
    }
    // The held (reordered) datagrams go out.
    void release_all() {
        for (auto& h : held_)
            send(h.bytes);
        held_.clear();
    }
    const RelayStats& stats() const { return s_; }
    void set_impairment(const Impairment& imp) { imp_ = imp; }

  private:
    struct Held {
        std::vector<uint8_t> bytes;
        int after;  // forwarded datagrams still to pass before this one
    };
    uint32_t pct() { return rng_() % 100; }

    void send(const std::vector<uint8_t>& d) {
        out_.send_to(boost::asio::buffer(d), to_);
        ++s_.forwarded;
    }
    void forward(const std::vector<uint8_t>& d) {
        send(d);
        for (auto it = held_.begin(); it != held_.end();) {
            if (--it->after <= 0) {
                send(it->bytes);
                it = held_.erase(it);
            } else {
                ++it;
            }
        }
    }
    void inject_foreign() {
        auto& f = foreign_frames_[0];
        f.frame_index = foreign_index_++;
        auto ds = foreign_->encode(f, {});
        ASSERT_TRUE(ds.ok());
        auto& d = ds->front();
        ASSERT_TRUE(stamp_transmit(d, steady_ns()).ok());
        ++s_.foreign;
        forward(d);
    }

    void handle(std::vector<uint8_t> d) {
        ++s_.in;
        auto h = parse_header(d);
        ASSERT_TRUE(h.ok()) << "the publisher sent a bad datagram: " << h.error().message;
        const bool frame = h->type == PacketType::frame;
        // Announces pass untouched: the stream is found before its first keyframe.
        if (frame && pct() < uint32_t(imp_.drop_pct)) {
            ++s_.dropped;
            s_.damaged_frames.insert(h->frame_id);
        } else if (frame && pct() < uint32_t(imp_.truncate_pct)) {
            ++s_.truncated;
            s_.damaged_frames.insert(h->frame_id);
            d.resize(rng_() % d.size());  // 0 .. size-1 bytes
            forward(d);
        } else if (frame && pct() < uint32_t(imp_.flip_pct)) {
            ++s_.flipped;
            s_.damaged_frames.insert(h->frame_id);
            const size_t bit = rng_() % (d.size() * 8);
            d[bit / 8] ^= uint8_t(1u << (bit % 8));
            forward(d);
        } else if (frame && pct() < uint32_t(imp_.reorder_pct)) {
            ++s_.reordered;
            held_.push_back({std::move(d), int(1 + rng_() % 6)});
        } else {
            forward(d);
            if (frame && pct() < uint32_t(imp_.dup_pct)) {
                ++s_.duplicated;
                forward(d);
            }
        }
        if (imp_.foreign_every > 0 && s_.in % uint64_t(imp_.foreign_every) == 0)
            inject_foreign();
    }

    Impairment imp_;
    std::mt19937 rng_;
    boost::asio::io_context io_;
    std::unique_ptr<UdpReceiver> in_;
    boost::asio::ip::udp::socket out_;
    boost::asio::ip::udp::endpoint to_;
    std::vector<Held> held_;
    std::unique_ptr<Encoder> foreign_;
    std::vector<core::MeshFrame> foreign_frames_;
    uint64_t foreign_index_ = 0;
    RelayStats s_;
};

// Checks one received frame against what was sent; returns the number of lost vertices.
size_t check_frame(const ReceivedFrame& r, const core::MeshFrame& sent) {
    const DecodedFrame& f = r.frame;
    EXPECT_EQ(f.frame_id, sent.frame_index);
    EXPECT_EQ(f.mesh.frame_index, sent.frame_index);
    EXPECT_EQ(f.capture_ns, sent.capture_ns);
    EXPECT_EQ(f.mesh.pos_mm.size(), sent.pos_mm.size());
    EXPECT_EQ(f.mesh.state.size(), sent.state.size());
    if (f.mesh.pos_mm.size() != sent.pos_mm.size() || f.mesh.state.size() != sent.state.size())
        return 0;
    EXPECT_EQ(f.mesh.topology->grid_uv, sent.topology->grid_uv);
    const double tol = kQuantStepMm / 2 + 1e-4;
    size_t lost = 0;
    for (size_t k = 0; k < sent.pos_mm.size(); ++k) {
        if (f.mesh.state[k] == core::VertexState::lost) {
            ++lost;  // never sent as lost: the receiver's mark for a missing fragment
            continue;
        }
        EXPECT_EQ(f.mesh.state[k], sent.state[k]) << "frame " << f.frame_id << " vertex " << k;
        const cv::Point3f d = f.mesh.pos_mm[k] - sent.pos_mm[k];
        EXPECT_LE(std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)}), tol)
            << "frame " << f.frame_id << " vertex " << k << ": corrupted";
    }
    EXPECT_EQ(lost, f.vertices_lost_in_transit) << "frame " << f.frame_id;
    if (f.complete()) {
        EXPECT_EQ(lost, 0u);
    }
    return lost;
}

struct RunResult {
    RelayStats relay;
    DecoderCounters decoder;
    PublisherCounters publisher;
    std::set<uint64_t> complete, partial;
    std::vector<std::string> log;
    uint64_t received = 0;
    // The lowest frame id of a valid datagram of the stream that reached the receiver: frames
    // before it are unknown to the receiver (as for one that joins a running stream).
    uint64_t first_frame_seen = UINT64_MAX;
};

// Publishes `frames` (+ `tail` clean frames so every impaired frame is resolved) through a relay.
RunResult run_through_relay(const Impairment& imp, uint32_t seed, int frames,
                            const fs::path& recording = {}) {
    RunResult res;
    constexpr int kTail = 4;
    const auto sent = make_frames(frames + kTail);

    ReceiverOptions ro;
    ro.listen = "127.0.0.1:0";
    auto rx = UdpReceiver::open(ro);
    EXPECT_TRUE(rx.ok()) << rx.error().message;
    if (!rx.ok())
        return res;
    Relay relay(imp, seed, (*rx)->local_endpoint());

    MeshPublisherOptions po;
    po.transport.destination = "127.0.0.1:" + std::to_string(relay.endpoint().port());
    po.encoder.stream_id = 0x5C1CA900;
    po.encoder.max_payload_bytes = 600;  // several fragments per frame
    po.encoder.keyframe_interval = 8;
    po.box_name = "test-box";
    auto pub = MeshPublisher::open(po, steady_ns);
    EXPECT_TRUE(pub.ok()) << pub.error().message;
    if (!pub.ok())
        return res;

    std::unique_ptr<StreamRecorder> rec;
    if (!recording.empty()) {
        auto r = StreamRecorder::open(recording);
        EXPECT_TRUE(r.ok()) << r.error().message;
        rec = std::move(*r);
    }
    StreamReceiverOptions so;
    so.decoder.partial_timeout_ns = 60'000'000'000;  // partial only by reorder window or flush
    StreamReceiver sr(so, [&](const std::string& l) { res.log.push_back(l); });
    sr.set_recorder(rec.get());

    uint64_t relayed = 0;
    auto receive = [&] {
        const uint64_t expected = relay.stats().forwarded;
        const int64_t deadline = steady_ns() + 5'000'000'000;
        while (relayed < expected && steady_ns() < deadline)
            relayed += (*rx)->poll(100'000'000, [&](std::span<const uint8_t> d, int64_t t) {
                if (auto h = parse_header(d);
                    h.ok() && h->type == PacketType::frame && h->stream_id == po.encoder.stream_id)
                    res.first_frame_seen = std::min(res.first_frame_seen, h->frame_id);
                sr.push(d, t);
            });
        EXPECT_EQ(relayed, expected) << "receiver: datagrams missing on loopback";
        while (auto f = sr.pop_frame()) {
            ++res.received;
            EXPECT_LT(f->frame.frame_id, sent.size());
            if (f->frame.frame_id >= sent.size())
                continue;
            check_frame(*f, sent[f->frame.frame_id]);
            EXPECT_TRUE(f->latency_ns.has_value());
            (f->frame.complete() ? res.complete : res.partial).insert(f->frame.frame_id);
        }
    };

    for (int i = 0; i < frames + kTail; ++i) {
        if (i == frames)
            relay.set_impairment({});  // the clean tail
        const uint64_t before = (**pub).counters().datagrams_sent;
        EXPECT_TRUE((**pub).publish(sent[size_t(i)]));
        relay.pump((**pub).counters().datagrams_sent - before);
        if (i == frames - 1)
            relay.release_all();  // the clean tail comes after every held datagram
        receive();
    }
    sr.flush();
    receive();
    res.relay = relay.stats();
    res.decoder = sr.decoder_counters();
    res.publisher = (**pub).counters();
    EXPECT_TRUE(sr.last_announce().has_value());
    if (sr.last_announce()) {
        EXPECT_EQ(sr.last_announce()->box_name, "test-box");
    }
    EXPECT_EQ(sr.stream_id(), 0x5C1CA900u);
    return res;
}

TEST(UdpTransport, CleanStreamArrivesExactlyAndComplete) {
    const RunResult r = run_through_relay({}, 1, 30);
    EXPECT_EQ(r.complete.size(), 34u);
    EXPECT_TRUE(r.partial.empty());
    EXPECT_EQ(r.decoder.frames_complete, 34u);
    EXPECT_EQ(r.decoder.frames_partial + r.decoder.frames_lost + r.decoder.duplicates +
                  r.decoder.late + r.decoder.bad_checksum + r.decoder.truncated,
              0u);
    EXPECT_EQ(r.decoder.datagrams, r.relay.forwarded);
    EXPECT_EQ(r.publisher.send_failures, 0u);
    EXPECT_EQ(r.publisher.frames_sent, 34u);
    EXPECT_GE(r.publisher.announces_sent, 1u);
    EXPECT_GT(r.publisher.datagrams_sent, 34u * 2) << "several fragments per frame";
    EXPECT_TRUE(r.log.empty());
}

// Frames with loss: complete ones exact, partial ones with state lost where fragments are missing,
// and every frame accounted for.
void expect_loss_accounted(const RunResult& r, int frames) {
    const uint64_t total = uint64_t(frames) + 4;
    ASSERT_LT(r.first_frame_seen, total);
    EXPECT_EQ(r.decoder.frames_complete + r.decoder.frames_partial + r.decoder.frames_lost +
                  r.decoder.frames_no_topology,
              total - r.first_frame_seen)
        << [&] {
               std::string missing;
               for (uint64_t i = 0; i < total; ++i)
                   if (!r.complete.count(i) && !r.partial.count(i))
                       missing += " " + std::to_string(i);
               return "frames neither complete nor partial:" + missing + "; lost " +
                      std::to_string(r.decoder.frames_lost) + ", no topology " +
                      std::to_string(r.decoder.frames_no_topology);
           }();
    EXPECT_EQ(r.complete.size(), r.decoder.frames_complete);
    EXPECT_EQ(r.partial.size(), r.decoder.frames_partial);
    // A frame that lost a datagram in the relay can never come out complete.
    for (uint64_t id : r.complete)
        EXPECT_EQ(r.relay.damaged_frames.count(id), 0u) << "frame " << id;
    for (uint64_t i = uint64_t(frames); i < total; ++i)
        EXPECT_EQ(r.complete.count(i), 1u) << "clean tail frame " << i;
}

TEST(UdpTransport, TenPercentLoss) {
    Impairment imp;
    imp.drop_pct = 10;
    const RunResult r = run_through_relay(imp, 10, 60);
    EXPECT_GT(r.relay.dropped, 0u);
    expect_loss_accounted(r, 60);
    EXPECT_GT(r.decoder.frames_partial, 0u);
    EXPECT_GT(r.decoder.frames_complete, 30u);
    EXPECT_GT(r.decoder.vertices_lost, 0u);
}

TEST(UdpTransport, ThirtyPercentLoss) {
    Impairment imp;
    imp.drop_pct = 30;
    const RunResult r = run_through_relay(imp, 30, 60);
    expect_loss_accounted(r, 60);
    EXPECT_GT(r.decoder.frames_partial + r.decoder.frames_lost, 20u);
    EXPECT_GT(r.decoder.fragments_lost, 0u);
}

TEST(UdpTransport, ReorderedAndDuplicatedDatagramsStillComplete) {
    Impairment imp;
    imp.reorder_pct = 20;
    imp.dup_pct = 20;
    const RunResult r = run_through_relay(imp, 7, 40);
    EXPECT_GT(r.relay.reordered, 0u);
    EXPECT_GT(r.relay.duplicated, 0u);
    expect_loss_accounted(r, 40);
    // Every duplicate is recognised: as a duplicate, or as late once its frame is out (late also
    // counts reordered fragments that came after their frame was given up).
    EXPECT_LE(r.decoder.duplicates, r.relay.duplicated);
    EXPECT_GE(r.decoder.duplicates + r.decoder.late, r.relay.duplicated);
    EXPECT_TRUE(r.relay.damaged_frames.empty());
    // Reordering within the reorder window loses nothing.
    EXPECT_GT(r.decoder.frames_complete, 35u);
}

TEST(UdpTransport, TruncatedBitFlippedAndForeignDatagramsAreRejected) {
    Impairment imp;
    imp.truncate_pct = 8;
    imp.flip_pct = 8;
    imp.foreign_every = 5;
    const RunResult r = run_through_relay(imp, 42, 50);
    EXPECT_GT(r.relay.truncated, 0u);
    EXPECT_GT(r.relay.flipped, 0u);
    EXPECT_EQ(r.decoder.foreign_stream, r.relay.foreign);
    // Each damaged datagram is rejected by one check (a flip may hit any field).
    EXPECT_EQ(r.decoder.truncated + r.decoder.bad_magic + r.decoder.bad_version +
                  r.decoder.bad_checksum + r.decoder.malformed + r.decoder.foreign_stream -
                  r.relay.foreign,
              r.relay.truncated + r.relay.flipped);
    expect_loss_accounted(r, 50);
    // One log line for the foreign stream, not one per datagram.
    EXPECT_EQ(std::count_if(r.log.begin(), r.log.end(),
                            [](const std::string& l) {
                                return l.find("another stream") != std::string::npos;
                            }),
              1);
}

TEST(UdpTransport, EverythingAtOnceAndTheRecordingReplaysIdentically) {
    TempDir tmp("skincap_udp");
    const fs::path file = tmp.path() / "stream.skcrec";
    Impairment imp;
    imp.drop_pct = 10;
    imp.reorder_pct = 10;
    imp.dup_pct = 10;
    imp.truncate_pct = 5;
    imp.flip_pct = 5;
    imp.foreign_every = 7;
    const RunResult r = run_through_relay(imp, 99, 60, file);
    expect_loss_accounted(r, 60);

    // The recording holds every datagram the receiver got; replayed, it decodes the same way.
    auto reader = StreamRecordingReader::open(file);
    ASSERT_TRUE(reader.ok()) << reader.error().message;
    StreamReceiverOptions so;
    so.decoder.partial_timeout_ns = 60'000'000'000;
    StreamReceiver replay(so);
    RecordedDatagram d;
    std::set<uint64_t> complete;
    while ((*reader)->next(d)) {
        replay.push(d.bytes, d.receive_ns);
        while (auto f = replay.pop_frame())
            if (f->frame.complete())
                complete.insert(f->frame.frame_id);
    }
    replay.flush();
    while (auto f = replay.pop_frame())
        if (f->frame.complete())
            complete.insert(f->frame.frame_id);
    EXPECT_EQ((*reader)->counters().records, r.relay.forwarded);
    EXPECT_EQ((*reader)->counters().corrupt_records + (*reader)->counters().torn_tail_bytes, 0u);
    EXPECT_EQ(replay.decoder_counters(), r.decoder);
    EXPECT_EQ(complete, r.complete);
}

TEST(UdpTransport, FailedSendIsCountedAndTheFrameDropped) {
    // Broadcast without SO_BROADCAST: the kernel refuses every send (EACCES) at once.
    MeshPublisherOptions po;
    po.transport.destination = "255.255.255.255:9";
    po.encoder.max_payload_bytes = 600;
    auto pub = MeshPublisher::open(po, steady_ns);
    ASSERT_TRUE(pub.ok()) << pub.error().message;
    const auto frames = make_frames(3);
    for (const auto& f : frames)
        EXPECT_FALSE((**pub).publish(f));  // returns at once, no throw, no stall
    const PublisherCounters c = (**pub).counters();
    EXPECT_EQ(c.frames_dropped, 3u);
    EXPECT_EQ(c.frames_sent, 0u);
    EXPECT_EQ(c.datagrams_sent, 0u);
    EXPECT_GE(c.send_failures, 4u) << "one per frame plus the announce";
    EXPECT_THAT(c.last_error, ::testing::HasSubstr("255.255.255.255:9"));

    // A frame the encoder refuses (no topology) is dropped and counted too.
    core::MeshFrame bad;
    EXPECT_FALSE((**pub).publish(bad));
    EXPECT_EQ((**pub).counters().encode_failures, 1u);
    EXPECT_EQ((**pub).counters().frames_dropped, 4u);
}

TEST(UdpTransport, BadAddressesAndPortInUseAreNamed) {
    EXPECT_FALSE(parse_udp_endpoint("127.0.0.1", "--listen").ok());
    EXPECT_FALSE(parse_udp_endpoint("127.0.0.1:70000", "--listen").ok());
    EXPECT_FALSE(parse_udp_endpoint("nohost:5005", "--listen").ok());
    auto v6 = parse_udp_endpoint("[::1]:5005", "--listen");
    ASSERT_TRUE(v6.ok());
    EXPECT_TRUE(v6->address().is_v6());
    auto bad = parse_udp_endpoint("1.2.3:x", "--to");
    ASSERT_FALSE(bad.ok());
    EXPECT_THAT(bad.error().message, ::testing::HasSubstr("--to '1.2.3:x'"));

    ReceiverOptions ro;
    ro.listen = "127.0.0.1:0";
    auto a = UdpReceiver::open(ro);
    ASSERT_TRUE(a.ok());
    ro.listen = "127.0.0.1:" + std::to_string((*a)->local_endpoint().port());
    auto b = UdpReceiver::open(ro);
    ASSERT_FALSE(b.ok());
    EXPECT_THAT(b.error().message, ::testing::HasSubstr(ro.listen));
    EXPECT_EQ(b.error().code, Errc::unavailable);

    PublisherOptions po;
    po.destination = "127.0.0.1:5005";
    po.interface_address = "127.0.0.1";
    EXPECT_FALSE(UdpPublisher::open(po, steady_ns).ok()) << "an interface is for multicast";
    po.destination = "239.1.2.3:5005";
    po.interface_address = "eth0";
    EXPECT_FALSE(UdpPublisher::open(po, steady_ns).ok());
}

TEST(UdpTransport, MulticastOnLoopback) {
    // Group on 127.0.0.1: works where lo takes multicast (an IP_MULTICAST_IF of 127.0.0.1).
    ReceiverOptions ro;
    ro.listen = "239.255.77.1:0";
    ro.interface_address = "127.0.0.1";
    auto rx = UdpReceiver::open(ro);
    if (!rx.ok())
        GTEST_SKIP() << "cannot join a multicast group on 127.0.0.1 here: " << rx.error().message;
    EXPECT_TRUE((*rx)->multicast());
    MeshPublisherOptions po;
    po.transport.destination = "239.255.77.1:" + std::to_string((*rx)->local_endpoint().port());
    po.transport.interface_address = "127.0.0.1";
    po.transport.multicast_loopback = true;
    po.transport.multicast_ttl = 0;  // never leaves the host
    po.encoder.max_payload_bytes = 600;
    auto pub = MeshPublisher::open(po, steady_ns);
    // qemu-user does not emulate the multicast socket options (ENOPROTOOPT): the aarch64 run.
    if (!pub.ok() && pub.error().message.find("Protocol not available") != std::string::npos)
        GTEST_SKIP() << "multicast options not available here: " << pub.error().message;
    ASSERT_TRUE(pub.ok()) << pub.error().message;
    const auto frames = make_frames(5);
    for (const auto& f : frames)
        EXPECT_TRUE((**pub).publish(f)) << (**pub).counters().last_error;
    StreamReceiver sr;
    const uint64_t expected = (**pub).counters().datagrams_sent;
    uint64_t got = 0;
    const int64_t deadline = steady_ns() + 3'000'000'000;
    while (got < expected && steady_ns() < deadline)
        got +=
            (*rx)->poll(100'000'000, [&](std::span<const uint8_t> d, int64_t t) { sr.push(d, t); });
    if (got == 0)
        GTEST_SKIP() << "joined 239.255.77.1 on 127.0.0.1 but no multicast datagram came back "
                        "over lo (no multicast route on this machine's loopback)";
    EXPECT_EQ(got, expected);
    size_t complete = 0;
    while (auto f = sr.pop_frame()) {
        check_frame(*f, frames[f->frame.frame_id]);
        complete += f->frame.complete() ? 1 : 0;
    }
    EXPECT_EQ(complete, 5u);
}

// ---------------------------------------------------------------------------------------------
// Stream recording

std::vector<uint8_t> datagram_of(int i) {
    std::vector<uint8_t> d(size_t(20 + i * 37 % 300));
    for (size_t k = 0; k < d.size(); ++k)
        d[k] = uint8_t(k * 7 + size_t(i));
    return d;
}

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(StreamRecording, WritesAppendsAndSkipsATornTail) {
    TempDir tmp("skincap_rec");
    const fs::path file = tmp.path() / "a.skcrec";
    {
        auto rec = StreamRecorder::open(file);
        ASSERT_TRUE(rec.ok()) << rec.error().message;
        for (int i = 0; i < 10; ++i)
            ASSERT_TRUE((*rec)->append(1000 + i, datagram_of(i)).ok());
        EXPECT_EQ((*rec)->counters().records, 10u);
    }
    // A kill in the middle of the 10th record: cut it short.
    const size_t last = kRecordHeaderSize + datagram_of(9).size() + kRecordTrailerSize;
    fs::resize_file(file, fs::file_size(file) - last / 2);
    {
        auto r = StreamRecordingReader::open(file);
        ASSERT_TRUE(r.ok()) << r.error().message;
        RecordedDatagram d;
        int n = 0;
        while ((*r)->next(d)) {
            EXPECT_EQ(d.receive_ns, 1000 + n);
            EXPECT_EQ(d.bytes, datagram_of(n));
            ++n;
        }
        EXPECT_EQ(n, 9);
        EXPECT_EQ((*r)->counters().torn_tail_bytes, last - last / 2);
        EXPECT_EQ((*r)->counters().corrupt_records, 0u);
    }
    // Appending after the torn record (a recorder restarted): the torn one is skipped, the new
    // ones read.
    {
        auto rec = StreamRecorder::open(file);
        ASSERT_TRUE(rec.ok()) << rec.error().message;
        ASSERT_TRUE((*rec)->append(5000, datagram_of(50)).ok());
        ASSERT_TRUE((*rec)->append(5001, datagram_of(51)).ok());
    }
    auto r = StreamRecordingReader::open(file);
    ASSERT_TRUE(r.ok());
    RecordedDatagram d;
    std::vector<int64_t> times;
    while ((*r)->next(d))
        times.push_back(d.receive_ns);
    ASSERT_EQ(times.size(), 11u);
    EXPECT_EQ(times[9], 5000);
    EXPECT_EQ(times[10], 5001);
    EXPECT_EQ((*r)->counters().corrupt_records, 1u);
    EXPECT_EQ((*r)->counters().torn_tail_bytes, 0u);
}

TEST(StreamRecording, CorruptRecordMidFileIsSkippedAndOthersRead) {
    TempDir tmp("skincap_rec");
    const fs::path file = tmp.path() / "b.skcrec";
    {
        auto rec = StreamRecorder::open(file);
        ASSERT_TRUE(rec.ok());
        for (int i = 0; i < 5; ++i)
            ASSERT_TRUE((*rec)->append(i, datagram_of(i)).ok());
    }
    std::string bytes = slurp(file);
    // Flip a byte inside the datagram of record 2.
    size_t off = kRecordingFileHeaderSize;
    for (int i = 0; i < 2; ++i)
        off += kRecordHeaderSize + datagram_of(i).size() + kRecordTrailerSize;
    bytes[off + kRecordHeaderSize + 3] ^= 0x40;
    auto r = StreamRecordingReader::from_bytes(bytes, "b");
    ASSERT_TRUE(r.ok());
    RecordedDatagram d;
    std::vector<int64_t> times;
    while ((*r)->next(d))
        times.push_back(d.receive_ns);
    EXPECT_EQ(times, (std::vector<int64_t>{0, 1, 3, 4}));
    EXPECT_EQ((*r)->counters().corrupt_records, 1u);
    EXPECT_EQ((*r)->counters().skipped_bytes,
              kRecordHeaderSize + datagram_of(2).size() + kRecordTrailerSize);

    // Not a recording, or another version: refused with the reason.
    auto bad = StreamRecordingReader::from_bytes("hello world, not a recording", "x.skcrec");
    ASSERT_FALSE(bad.ok());
    EXPECT_THAT(bad.error().message, ::testing::HasSubstr("x.skcrec"));
    std::string v2 = bytes;
    v2[8] = 2;
    auto other = StreamRecordingReader::from_bytes(v2, "v2.skcrec");
    ASSERT_FALSE(other.ok());
    EXPECT_THAT(other.error().message, ::testing::HasSubstr("version 2"));
    std::ofstream(tmp.path() / "junk.skcrec") << "junk junk junk junk";
    EXPECT_FALSE(StreamRecorder::open(tmp.path() / "junk.skcrec").ok())
        << "never appends to a file that is not a recording";
}

TEST(StreamRecording, RecorderKilledWithSigkillLeavesAReadableFile) {
    TempDir tmp("skincap_rec");
    const fs::path file = tmp.path() / "killed.skcrec";
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        auto rec = StreamRecorder::open(file);
        if (!rec.ok())
            ::_exit(3);
        for (int64_t i = 0;; ++i)  // until killed
            if (!(*rec)->append(i, datagram_of(int(i % 1000))).ok())
                ::_exit(4);
    }
    // Let it write at least a few hundred kilobytes, then kill it mid-stride.
    const int64_t deadline = steady_ns() + 20'000'000'000;
    std::error_code ec;
    while (steady_ns() < deadline && (fs::file_size(file, ec) < 300'000 || ec))
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the recorder ended by itself: status " << status;

    auto r = StreamRecordingReader::open(file);
    ASSERT_TRUE(r.ok()) << r.error().message;
    RecordedDatagram d;
    int64_t n = 0;
    while ((*r)->next(d)) {
        ASSERT_EQ(d.receive_ns, n);
        ASSERT_EQ(d.bytes, datagram_of(int(n % 1000)));
        ++n;
    }
    EXPECT_GT(n, 100);
    EXPECT_EQ((*r)->counters().corrupt_records, 0u);
    // At most the record in flight is lost.
    EXPECT_LT((*r)->counters().torn_tail_bytes, kRecordHeaderSize + 400 + kRecordTrailerSize);
}

// ---------------------------------------------------------------------------------------------
// Clock offset

TEST(ClockOffset, MinimumOfReceiveMinusTransmitOverAWindow) {
    ClockOffsetEstimator est(1'000'000'000);  // 1 s
    EXPECT_FALSE(est.offset_ns().has_value());
    EXPECT_FALSE(est.latency_ns(0, 0).has_value());
    // Workstation clock = box clock + 5 s; path delays 300, 100, 700 us.
    const int64_t off = 5'000'000'000;
    est.add(1'000'000, 1'000'000 + off + 300'000);
    est.add(2'000'000, 2'000'000 + off + 100'000);
    est.add(3'000'000, 3'000'000 + off + 700'000);
    EXPECT_EQ(*est.offset_ns(), off + 100'000);
    // A frame captured 20 ms before its last datagram left, arriving 700 us after that.
    EXPECT_EQ(*est.latency_ns(3'000'000 - 20'000'000, 3'000'000 + off + 700'000),
              20'000'000 + 600'000);
    // 2 s later the fast sample has left the window.
    est.add(2'003'000'000, 2'003'000'000 + off + 400'000);
    EXPECT_EQ(*est.offset_ns(), off + 400'000);
    EXPECT_EQ(est.samples_in_window(), 1u);
    est.reset();
    EXPECT_FALSE(est.offset_ns().has_value());
}

TEST(ClockOffset, PercentileByNearestRank) {
    std::vector<int64_t> v{5, 1, 4, 2, 3};
    EXPECT_EQ(percentile(v, 50), 3);
    EXPECT_EQ(percentile(v, 100), 5);
    EXPECT_EQ(percentile(v, 0), 1);
    std::vector<int64_t> none;
    EXPECT_EQ(percentile(none, 50), 0);
}

}  // namespace
