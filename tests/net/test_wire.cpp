// SPDX-License-Identifier: Apache-2.0
// The wire format (docs/wire-format.md): round trip within half a quantisation step, fragments
// within the payload limit, keyframes, and the receiver under seeded loss, reordering,
// duplication, truncation, bit flips, a foreign stream and another version.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <vector>

#include "skincap/net/wire/crc32c.hpp"
#include "skincap/net/wire/wire.hpp"
#include "wire_sequence.hpp"

namespace skincap::net {
namespace {

using core::Scenario;
using Datagram = std::vector<uint8_t>;

constexpr uint32_t kStream = 0x5EC0DE01;

FrameHealth meta_for(uint64_t f) {
    FrameHealth m;
    m.processing_latency_ns = 4'000'000 + int64_t(f % 7) * 1000;
    m.dropped_frames = uint32_t(f / 100);
    m.unpaired_frames = 2;
    m.late_triggers = uint32_t(f / 50);
    m.failed_sends = 0;
    return m;
}

const testing::SimSequence& sequence(Scenario s) {
    static std::map<Scenario, testing::SimSequence> cache;
    auto it = cache.find(s);
    if (it == cache.end())
        it = cache.emplace(s, testing::make_sequence(s, 72, 5)).first;
    return it->second;
}

// Encodes a sequence; datagrams per frame, stamped with a transmit time.
std::vector<std::vector<Datagram>> encode_all(const testing::SimSequence& seq,
                                              EncoderConfig cfg = {kStream, 1400, 30}) {
    auto enc = Encoder::create(cfg);
    EXPECT_TRUE(enc.ok());
    std::vector<std::vector<Datagram>> out;
    for (const auto& f : seq.frames) {
        auto d = enc->encode(f, meta_for(f.frame_index));
        EXPECT_TRUE(d.ok()) << d.error().message;
        for (auto& g : *d)
            EXPECT_TRUE(stamp_transmit(g, f.capture_ns + 5'000'000).ok());
        out.push_back(std::move(*d));
    }
    return out;
}

float quantised(float v) {
    return float(std::nearbyint(double(v) * 32.0) / 32.0);
}

// Every vertex that arrived equals the sent one within half a step (exactly its quantised value),
// with its state; every other vertex is lost. Returns the vertices that arrived.
size_t expect_matches(const DecodedFrame& d, const core::MeshFrame& sent) {
    EXPECT_EQ(d.frame_id, sent.frame_index);
    EXPECT_EQ(d.capture_ns, sent.capture_ns);
    EXPECT_EQ(d.mesh.topology->grid_uv, sent.topology->grid_uv);
    EXPECT_EQ(d.mesh.topology->quads, sent.topology->quads);
    EXPECT_EQ(d.mesh.pos_mm.size(), sent.pos_mm.size());
    size_t arrived = 0, lost = 0;
    for (size_t i = 0; i < sent.pos_mm.size(); ++i) {
        const auto& p = d.mesh.pos_mm[i];
        const auto& q = sent.pos_mm[i];
        const bool exact = p.x == quantised(q.x) && p.y == quantised(q.y) &&
                           p.z == quantised(q.z) && d.mesh.state[i] == sent.state[i];
        if (exact) {
            EXPECT_LE(std::fabs(p.x - q.x), kQuantStepMm / 2 + 1e-6);
            EXPECT_LE(std::fabs(p.y - q.y), kQuantStepMm / 2 + 1e-6);
            EXPECT_LE(std::fabs(p.z - q.z), kQuantStepMm / 2 + 1e-6);
            ++arrived;
        } else {
            EXPECT_EQ(d.mesh.state[i], core::VertexState::lost) << "vertex " << i;
            ++lost;
        }
    }
    EXPECT_EQ(lost, d.vertices_lost_in_transit);
    if (d.complete()) {
        EXPECT_EQ(arrived, sent.pos_mm.size());
    }
    return arrived;
}

std::vector<DecodedFrame> drain(Decoder& dec) {
    std::vector<DecodedFrame> out;
    while (auto f = dec.pop_frame())
        out.push_back(std::move(*f));
    return out;
}

TEST(Crc32c, CheckValue) {
    const uint8_t s[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    EXPECT_EQ(crc32c(s), 0xE3069283u);
    EXPECT_EQ(crc32c_update(crc32c(std::span(s, 4)), std::span(s + 4, 5)), 0xE3069283u);
}

TEST(Wire, RoundTripWithinHalfAStepStatesAndTopologyExact) {
    for (Scenario s : {Scenario::rest, Scenario::occlusion, Scenario::fast}) {
        const auto& seq = sequence(s);
        ASSERT_FALSE(seq.frames.empty());
        const auto dgrams = encode_all(seq);
        Decoder dec;
        int64_t rx = 0;
        for (const auto& fr : dgrams)
            for (const auto& d : fr) {
                EXPECT_LE(d.size(), kDefaultMaxPayloadBytes);
                EXPECT_TRUE(dec.push(d, rx += 1000).ok());
            }
        dec.flush();
        const auto out = drain(dec);
        ASSERT_EQ(out.size(), seq.frames.size());
        for (size_t i = 0; i < out.size(); ++i) {
            EXPECT_TRUE(out[i].complete());
            expect_matches(out[i], seq.frames[i]);
            EXPECT_TRUE(out[i].meta_received);
            EXPECT_EQ(out[i].meta, meta_for(i));
            EXPECT_EQ(out[i].mesh.report.state_counts, seq.frames[i].report.state_counts);
            EXPECT_EQ(out[i].mesh.report.edge_mean_mm, seq.frames[i].report.edge_mean_mm);
            EXPECT_EQ(out[i].mesh.report.edge_sigma_mm, seq.frames[i].report.edge_sigma_mm);
            EXPECT_EQ(out[i].transmit_ns, seq.frames[i].capture_ns + 5'000'000);
            EXPECT_EQ(out[i].keyframe, i % 30 == 0);
        }
        EXPECT_EQ(dec.counters().frames_complete, seq.frames.size());
        EXPECT_EQ(dec.counters().datagrams_ok, dec.counters().datagrams);
    }
}

TEST(Wire, BytesPerVertexTargetOverSimulatedSequences) {
    // Every byte of every datagram, keyframes (every 60 frames: 1 s) included.
    for (Scenario s : {Scenario::rest, Scenario::bulge, Scenario::occlusion, Scenario::fast,
                       Scenario::flexion}) {
        const auto& seq = sequence(s);
        const auto dgrams = encode_all(seq, {kStream, 1400, 60});
        size_t bytes = 0, vertices = 0, n_dgrams = 0;
        for (size_t f = 0; f < dgrams.size(); ++f) {
            for (const auto& d : dgrams[f])
                bytes += d.size();
            n_dgrams += dgrams[f].size();
            vertices += seq.frames[f].pos_mm.size();
        }
        const double bpv = double(bytes) / double(vertices);
        std::printf("%-10s %zu vertices, %zu frames, %.2f datagrams/frame: %.3f bytes/vertex\n",
                    core::scenario_name(s), seq.frames[0].pos_mm.size(), seq.frames.size(),
                    double(n_dgrams) / double(dgrams.size()), bpv);
        EXPECT_EQ(seq.frames[0].pos_mm.size(), 800u);
        EXPECT_LE(bpv, 4.0) << core::scenario_name(s);
    }
}

// Loss: seeded, 10% and 30% of datagrams dropped. Complete frames decode exactly; in partial ones
// the vertices of the lost fragments (only those) are lost.
TEST(Wire, SeededLossCostsOnlyTheLostVertices) {
    const auto& seq = sequence(Scenario::occlusion);
    const auto dgrams = encode_all(seq);
    for (double loss : {0.10, 0.30}) {
        std::mt19937_64 rng(42);
        std::bernoulli_distribution drop(loss);
        Decoder dec;
        int64_t rx = 0;
        size_t dropped = 0, sent = 0, frames_all_dropped = 0;
        std::vector<size_t> expect_arrived(seq.frames.size(), 0);
        for (size_t f = 0; f < dgrams.size(); ++f) {
            size_t got = 0;
            for (const auto& d : dgrams[f]) {
                ++sent;
                if (drop(rng)) {
                    ++dropped;
                    continue;
                }
                ++got;
                expect_arrived[f] += parse_header(d)->vertex_count;
                EXPECT_TRUE(dec.push(d, rx += 1000).ok());
            }
            frames_all_dropped += got == 0;
        }
        dec.flush();
        const auto out = drain(dec);
        const auto& c = dec.counters();
        size_t partial = 0;
        for (const auto& d : out) {
            const size_t arrived = expect_matches(d, seq.frames[d.frame_id]);
            EXPECT_EQ(arrived, expect_arrived[d.frame_id]) << "frame " << d.frame_id;
            partial += !d.complete();
        }
        // Frames are lost whole only when every datagram of them went, or their keyframe's
        // topology never completed (not here: the first keyframe arrives in these seeds).
        EXPECT_EQ(c.frames_complete + c.frames_partial, out.size());
        EXPECT_EQ(c.frames_partial, partial);
        EXPECT_EQ(c.frames_complete + c.frames_partial + c.frames_lost + c.frames_no_topology,
                  seq.frames.size());
        EXPECT_EQ(c.datagrams_ok, sent - dropped);
        EXPECT_GT(c.frames_partial, 0u);
        size_t lost_vertices = 0;
        for (const auto& d : out)
            lost_vertices += d.vertices_lost_in_transit;
        EXPECT_EQ(c.vertices_lost, lost_vertices);
        std::printf(
            "loss %.0f%%: %zu of %zu datagrams dropped; %llu complete, %llu partial, %llu "
            "lost, %llu without topology; %llu vertices lost\n",
            loss * 100, dropped, sent, (unsigned long long)c.frames_complete,
            (unsigned long long)c.frames_partial, (unsigned long long)c.frames_lost,
            (unsigned long long)c.frames_no_topology, (unsigned long long)c.vertices_lost);
        EXPECT_EQ(c.frames_lost, frames_all_dropped);
    }
}

// Reordering (a seeded shuffle within a window of 4 datagrams) and duplicates (every 5th
// datagram twice, some much later): every frame complete and exact, duplicates counted.
TEST(Wire, ReorderingAndDuplicates) {
    const auto& seq = sequence(Scenario::fast);
    const auto dgrams = encode_all(seq);
    std::vector<Datagram> flat;
    for (const auto& f : dgrams)
        flat.insert(flat.end(), f.begin(), f.end());
    std::mt19937_64 rng(7);
    for (size_t i = 0; i + 4 <= flat.size(); i += 4)
        std::shuffle(flat.begin() + long(i), flat.begin() + long(i + 4), rng);
    std::vector<Datagram> stream;
    size_t dups = 0;
    for (size_t i = 0; i < flat.size(); ++i) {
        stream.push_back(flat[i]);
        if (i % 5 == 0) {
            stream.push_back(flat[i]);
            ++dups;
        }
    }
    Decoder dec;
    int64_t rx = 0;
    for (const auto& d : stream)
        (void)dec.push(d, rx += 1000);
    dec.flush();
    const auto out = drain(dec);
    ASSERT_EQ(out.size(), seq.frames.size());
    for (const auto& d : out) {
        EXPECT_TRUE(d.complete());
        expect_matches(d, seq.frames[d.frame_id]);
    }
    EXPECT_EQ(dec.counters().duplicates, dups);
    EXPECT_EQ(dec.counters().frames_complete, seq.frames.size());
    EXPECT_EQ(dec.counters().late, 0u);

    // A datagram far behind (after its frame was flushed) is late or a duplicate, never output.
    EXPECT_FALSE(dec.push(flat[0], rx += 1000).ok());
    EXPECT_EQ(dec.counters().duplicates + dec.counters().late, dups + 1);
    EXPECT_FALSE(dec.pop_frame());
}

// An ordinary frame's fragment that overtakes its keyframe's is held and decoded once the
// topology arrives; a fragment whose frame was flushed as partial counts as late.
TEST(Wire, OrdinaryFragmentBeforeTheKeyframeAndLateFragment) {
    const auto& seq = sequence(Scenario::rest);
    const auto dgrams = encode_all(seq);
    Decoder dec;
    EXPECT_TRUE(dec.push(dgrams[1][0], 1).ok());  // frame 1 before keyframe 0
    for (const auto& d : dgrams[0])
        EXPECT_TRUE(dec.push(d, 2).ok());
    EXPECT_TRUE(dec.push(dgrams[1][1], 3).ok());
    auto a = dec.pop_frame(), b = dec.pop_frame();
    ASSERT_TRUE(a && b);
    EXPECT_TRUE(a->complete() && b->complete());
    expect_matches(*a, seq.frames[0]);
    expect_matches(*b, seq.frames[1]);
    // Frame 2 loses fragment 1; frames 3..5 push it out of the reorder window (3 frames).
    EXPECT_TRUE(dec.push(dgrams[2][0], 4).ok());
    for (size_t f = 3; f <= 5; ++f)
        for (const auto& d : dgrams[f])
            EXPECT_TRUE(dec.push(d, 5).ok());
    std::vector<DecodedFrame> out = drain(dec);
    ASSERT_EQ(out.size(), 4u);
    const auto p = std::find_if(out.begin(), out.end(), [](auto& d) { return d.frame_id == 2; });
    ASSERT_NE(p, out.end());
    EXPECT_FALSE(p->complete());
    EXPECT_EQ(p->fragment_received, (std::vector<bool>{true, false}));
    expect_matches(*p, seq.frames[2]);
    EXPECT_FALSE(dec.push(dgrams[2][1], 6).ok());
    EXPECT_EQ(dec.counters().late, 1u);
    EXPECT_EQ(dec.counters().fragments_lost, 1u);
}

// Partial frames also leave after partial_timeout_ns, without newer frames.
TEST(Wire, PartialFrameFlushedOnTimeout) {
    const auto& seq = sequence(Scenario::rest);
    const auto dgrams = encode_all(seq);
    Decoder dec;
    for (const auto& d : dgrams[0])
        EXPECT_TRUE(dec.push(d, 0).ok());
    EXPECT_TRUE(dec.push(dgrams[1][0], 1'000'000).ok());
    ASSERT_TRUE(dec.pop_frame());
    EXPECT_FALSE(dec.pop_frame());
    // Frame 1 is 100 ms old when an announce arrives: it leaves partial.
    Announce an;
    an.stream_id = kStream;
    an.box_name = "box";
    auto ad = encode_announce(an);
    ASSERT_TRUE(ad.ok());
    EXPECT_TRUE(dec.push(dgrams[2][0], 101'000'000).ok());
    auto f = dec.pop_frame();
    ASSERT_TRUE(f);
    EXPECT_EQ(f->frame_id, 1u);
    EXPECT_FALSE(f->complete());
}

// Truncated and bit-flipped copies of every datagram beside the originals: all rejected with a
// counter, every frame complete and exact.
TEST(Wire, TruncatedAndBitFlippedDatagramsNeverOutput) {
    const auto& seq = sequence(Scenario::bulge);
    const auto dgrams = encode_all(seq);
    std::mt19937_64 rng(11);
    Decoder dec;
    int64_t rx = 0;
    size_t corrupted = 0;
    for (const auto& fr : dgrams)
        for (const auto& d : fr) {
            Datagram t(d.begin(), d.begin() + long(rng() % d.size()));
            Datagram b = d;
            const size_t bit = rng() % (b.size() * 8);
            b[bit / 8] ^= uint8_t(1u << (bit % 8));
            Datagram b2 = d;  // two flips in the payload
            for (int k = 0; k < 2; ++k) {
                const size_t pb = kHeaderBytes * 8 + rng() % ((b2.size() - kHeaderBytes) * 8);
                b2[pb / 8] ^= uint8_t(1u << (pb % 8));
            }
            EXPECT_FALSE(dec.push(t, rx += 1000).ok());
            EXPECT_FALSE(dec.push(b, rx += 1000).ok());
            EXPECT_FALSE(dec.push(b2, rx += 1000).ok());
            corrupted += 3;
            EXPECT_TRUE(dec.push(d, rx += 1000).ok());
        }
    dec.flush();
    const auto out = drain(dec);
    ASSERT_EQ(out.size(), seq.frames.size());
    for (const auto& d : out) {
        EXPECT_TRUE(d.complete());
        expect_matches(d, seq.frames[d.frame_id]);
    }
    const auto& c = dec.counters();
    EXPECT_EQ(c.truncated + c.bad_checksum + c.bad_magic + c.bad_version + c.foreign_stream,
              corrupted);
    EXPECT_GT(c.truncated, 0u);
    EXPECT_GT(c.bad_checksum, 0u);
    EXPECT_EQ(c.malformed, 0u);
    EXPECT_EQ(c.frames_partial, 0u);
}

// Another box's stream interleaved and a datagram of another protocol version: counted, rejected.
TEST(Wire, ForeignStreamAndBadVersionRejected) {
    const auto& seq = sequence(Scenario::flexion);
    const auto ours = encode_all(seq);
    const auto theirs = encode_all(sequence(Scenario::fast), {0x0BADF00D, 1400, 30});
    Decoder dec;
    int64_t rx = 0;
    Announce an;
    an.stream_id = kStream;
    an.box_name = "skincap-1";
    an.frame_rate_mhz = 60000;
    an.vertex_count = 800;
    an.keyframe_interval = 30;
    an.max_payload_bytes = 1400;
    auto ad = encode_announce(an);
    ASSERT_TRUE(ad.ok());
    ASSERT_TRUE(stamp_transmit(*ad, 77).ok());
    EXPECT_TRUE(dec.push(*ad, rx).ok());  // locks onto our stream before any keyframe
    EXPECT_EQ(dec.stream_id(), kStream);
    auto got = dec.pop_announce();
    ASSERT_TRUE(got);
    an.transmit_ns = 77;
    EXPECT_EQ(*got, an);
    size_t foreign = 0, versions = 0;
    for (size_t f = 0; f < ours.size(); ++f) {
        for (const auto& d : theirs[f]) {
            EXPECT_FALSE(dec.push(d, rx += 1000).ok());
            ++foreign;
        }
        for (const auto& d : ours[f]) {
            Datagram v2 = d;
            v2[4] = 2;
            EXPECT_FALSE(dec.push(v2, rx += 1000).ok());
            ++versions;
            EXPECT_TRUE(dec.push(d, rx += 1000).ok());
        }
    }
    dec.flush();
    const auto out = drain(dec);
    ASSERT_EQ(out.size(), seq.frames.size());
    for (const auto& d : out) {
        EXPECT_TRUE(d.complete());
        EXPECT_EQ(d.stream_id, kStream);
        expect_matches(d, seq.frames[d.frame_id]);
    }
    EXPECT_EQ(dec.counters().foreign_stream, foreign);
    EXPECT_EQ(dec.counters().bad_version, versions);
    EXPECT_EQ(dec.counters().announces, 1u);
}

TEST(Wire, FragmentsWithinConfiguredPayloadEachDecodeAlone) {
    const auto& seq = sequence(Scenario::fast);
    for (size_t max : {256u, 576u, 1400u, 9000u}) {
        auto enc = Encoder::create({kStream, max, 60});
        ASSERT_TRUE(enc.ok());
        for (size_t f = 0; f < 3; ++f) {
            auto dg = enc->encode(seq.frames[f], {});
            ASSERT_TRUE(dg.ok());
            uint32_t next = 0;
            for (size_t i = 0; i < dg->size(); ++i) {
                const auto& d = (*dg)[i];
                EXPECT_LE(d.size(), max);
                auto h = parse_header(d);
                ASSERT_TRUE(h.ok());
                EXPECT_EQ(h->fragment_index, i);
                EXPECT_EQ(h->fragment_count, dg->size());
                EXPECT_EQ(h->first_vertex, next);
                next += h->vertex_count;
            }
            EXPECT_EQ(next, 800u);
            if (max == 9000) {
                EXPECT_EQ(dg->size(), 1u);
            }
        }
    }
    // Only one fragment of each frame reaches a fresh decoder (keyframe first): that one decodes.
    auto enc = Encoder::create({kStream, 256, 60});
    auto k = enc->encode(seq.frames[0], {});
    auto o = enc->encode(seq.frames[1], {});
    ASSERT_TRUE(k.ok() && o.ok());
    Decoder dec;
    for (const auto& d : *k)
        EXPECT_TRUE(dec.push(d, 0).ok());
    const size_t mid = o->size() / 2;
    EXPECT_TRUE(dec.push((*o)[mid], 1).ok());
    dec.flush();
    auto out = drain(dec);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_EQ(expect_matches(out[1], seq.frames[1]), parse_header((*o)[mid])->vertex_count);
    EXPECT_FALSE(out[1].meta_received);
}

TEST(Wire, KeyframesOnIntervalTopologyChangeAndRequest) {
    const auto& seq = sequence(Scenario::rest);
    auto enc = Encoder::create({kStream, 1400, 4});
    ASSERT_TRUE(enc.ok());
    auto is_key = [](const std::vector<Datagram>& d) {
        return (parse_header(d[0])->flags & flags::keyframe) != 0;
    };
    std::vector<bool> keys;
    for (size_t f = 0; f < 9; ++f)
        keys.push_back(is_key(*enc->encode(seq.frames[f], {})));
    EXPECT_EQ(keys, (std::vector<bool>{1, 0, 0, 0, 1, 0, 0, 0, 1}));
    EXPECT_EQ(enc->topology_id(), 1u);
    enc->force_keyframe();
    EXPECT_TRUE(is_key(*enc->encode(seq.frames[9], {})));
    // A grown lattice: new topology id, keyframe.
    core::MeshFrame grown = seq.frames[10];
    auto uv = grown.topology->grid_uv;
    uv.emplace_back(1000, 1000);
    grown.topology = std::make_shared<const core::MeshTopology>(core::MeshTopology::from_grid(uv));
    grown.pos_mm.emplace_back(1, 2, 3);
    grown.state.push_back(core::VertexState::interpolated);
    auto g = enc->encode(grown, {});
    ASSERT_TRUE(g.ok());
    EXPECT_TRUE(is_key(*g));
    EXPECT_EQ(enc->topology_id(), 2u);
    EXPECT_EQ(parse_header((*g)[0])->topology_id, 2u);
    // The same grid in a new object is no change.
    core::MeshFrame same = seq.frames[11];
    same.topology = std::make_shared<const core::MeshTopology>(*seq.frames[11].topology);
    auto s = enc->encode(same, {});
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(enc->topology_id(), 3u);  // back to the original grid: a change again
}

TEST(Wire, EncoderRejectsWhatItCannotSend) {
    const auto& seq = sequence(Scenario::rest);
    EXPECT_FALSE(Encoder::create({0, 1400, 60}).ok());
    EXPECT_FALSE(Encoder::create({kStream, 100, 60}).ok());
    EXPECT_FALSE(Encoder::create({kStream, 1400, 0}).ok());
    auto enc = Encoder::create({kStream, 1400, 60});
    core::MeshFrame f = seq.frames[0];
    f.pos_mm[5].y = std::nanf("");
    auto r = enc->encode(f, {});
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("vertex 5"), std::string::npos) << r.error().message;
    f = seq.frames[0];
    f.state.pop_back();
    EXPECT_FALSE(enc->encode(f, {}).ok());
    f.topology = nullptr;
    EXPECT_FALSE(enc->encode(f, {}).ok());
    Datagram junk(10, 0);
    EXPECT_FALSE(stamp_transmit(junk, 1).ok());
    Announce a;
    a.stream_id = kStream;
    a.box_name = std::string(65, 'x');
    EXPECT_FALSE(encode_announce(a).ok());
}

// --- a topology closed on itself (core::MeshTopology::period) ---

// A sleeve: 12 corners around (u, closed on itself: quads across the seam between u = 11 and
// u = 0) by 20 along (v, open).
constexpr int kAround = 12, kAlong = 20;  // 240 vertices: several fragments of 256 bytes

std::shared_ptr<const core::MeshTopology> sleeve_topology(cv::Point2i period = {kAround, 0}) {
    std::vector<cv::Point2i> uv;
    for (int u = 0; u < kAround; ++u)
        for (int v = 0; v < kAlong; ++v)
            uv.emplace_back(u, v);
    return std::make_shared<const core::MeshTopology>(core::MeshTopology::from_grid(uv, period));
}

core::MeshFrame sleeve_frame(uint64_t index, std::shared_ptr<const core::MeshTopology> topo) {
    core::MeshFrame m;
    m.frame_index = index;
    m.capture_ns = int64_t(index) * 16'666'667;
    m.topology = std::move(topo);
    for (const cv::Point2i& g : m.topology->grid_uv) {
        const double a = 2 * M_PI * g.x / kAround;
        m.pos_mm.emplace_back(float(40 * std::cos(a) + 0.3 * double(index)),
                              float(40 * std::sin(a)), float(300 + 5 * g.y + 0.01 * g.x));
        m.state.push_back(g.x == 3 ? core::VertexState::one_view : core::VertexState::triangulated);
    }
    m.update_report();
    return m;
}

void fix_crc(Datagram& d) {
    std::fill(d.begin() + 52, d.begin() + 56, uint8_t(0));
    const uint32_t c = crc32c(d);
    for (int k = 0; k < 4; ++k)
        d[52 + size_t(k)] = uint8_t(c >> (8 * k));
}

// The encoded datagrams of 4 sleeve frames, keyframes every 2, in small datagrams (several
// fragments per frame).
std::vector<std::vector<Datagram>> encode_sleeve(
    std::shared_ptr<const core::MeshTopology> topo = sleeve_topology()) {
    auto enc = Encoder::create({kStream, 256, 2});
    EXPECT_TRUE(enc.ok());
    std::vector<std::vector<Datagram>> out;
    for (uint64_t f = 0; f < 4; ++f) {
        auto d = enc->encode(sleeve_frame(f, topo), meta_for(f));
        EXPECT_TRUE(d.ok()) << d.error().message;
        out.push_back(d.ok() ? *d : std::vector<Datagram>{});
    }
    return out;
}

TEST(Wire, PeriodicTopologyRoundTripsWithItsSeamQuads) {
    const auto topo = sleeve_topology();
    ASSERT_EQ(topo->period, cv::Point2i(kAround, 0));
    // Around the seam too: 12 x 19 quads (11 x 19 if it were open), among them u = 11 to u = 0.
    ASSERT_EQ(topo->quads.size(), size_t(kAround * (kAlong - 1)));
    const uint32_t at_11_0 = uint32_t(11 * kAlong), at_0_0 = 0;
    EXPECT_NE(std::find_if(topo->quads.begin(), topo->quads.end(),
                           [&](const auto& q) { return q[0] == at_11_0 && q[1] == at_0_0; }),
              topo->quads.end());
    const auto dgrams = encode_sleeve(topo);
    ASSERT_EQ(dgrams.size(), 4u);
    ASSERT_GT(dgrams[0].size(), 1u);  // the period travels in every keyframe fragment
    Decoder dec;
    int64_t rx = 0;
    for (const auto& fr : dgrams)
        for (const auto& d : fr) {
            const auto h = parse_header(d);
            ASSERT_TRUE(h.ok());
            const bool key = (h->flags & flags::keyframe) != 0;
            EXPECT_EQ((h->flags & flags::periodic) != 0, key);
            if (key) {  // period_u, period_v right after total_vertices
                const size_t off = kHeaderBytes + (h->fragment_index == 0 ? kMetaBytes : 0) + 4;
                EXPECT_EQ(d[off] | d[off + 1] << 8, kAround);
                EXPECT_EQ(d[off + 2] | d[off + 3] << 8, 0);
            }
            EXPECT_TRUE(dec.push(d, rx += 1000).ok());
        }
    dec.flush();
    const auto out = drain(dec);
    ASSERT_EQ(out.size(), 4u);
    for (size_t i = 0; i < out.size(); ++i) {
        EXPECT_TRUE(out[i].complete());
        EXPECT_EQ(out[i].keyframe, i % 2 == 0);
        EXPECT_EQ(out[i].mesh.topology->period, topo->period);
        EXPECT_EQ(out[i].mesh.topology->neighbours, topo->neighbours);
        expect_matches(out[i], sleeve_frame(i, topo));  // grid, quads, positions, states
    }
    EXPECT_EQ(dec.counters().malformed, 0u);
}

TEST(Wire, OpenTopologiesCarryNoPeriod) {
    const auto dgrams = encode_all(sequence(Scenario::rest));
    for (const auto& fr : dgrams)
        for (const auto& d : fr)
            EXPECT_EQ(parse_header(d)->flags & flags::periodic, 0);
    // A sleeve cut open: the same grid without the seam's quads, no period on the wire.
    const auto open = sleeve_topology({0, 0});
    const auto o = encode_sleeve(open);
    Decoder dec;
    for (const auto& fr : o)
        for (const auto& d : fr) {
            EXPECT_EQ(parse_header(d)->flags & flags::periodic, 0);
            EXPECT_TRUE(dec.push(d, 0).ok());
        }
    dec.flush();
    const auto out = drain(dec);
    ASSERT_EQ(out.size(), 4u);
    EXPECT_EQ(out[0].mesh.topology->period, cv::Point2i(0, 0));
    EXPECT_EQ(out[0].mesh.topology->quads.size(), size_t((kAround - 1) * (kAlong - 1)));
}

TEST(Wire, InvalidPeriodsAndMisplacedPeriodicFlagRejected) {
    const auto dgrams = encode_sleeve();
    const size_t off0 = kHeaderBytes + kMetaBytes + 4;  // period_u in fragment 0 of a keyframe
    for (const auto& [pu, pv] : std::vector<std::pair<int, int>>{
             {0, 0}, {1, 0}, {2, 0}, {0, 2}, {32768, 0}, {12, 40000}, {65535, 65535}}) {
        Datagram d = dgrams[0][0];
        d[off0] = uint8_t(pu), d[off0 + 1] = uint8_t(pu >> 8);
        d[off0 + 2] = uint8_t(pv), d[off0 + 3] = uint8_t(pv >> 8);
        fix_crc(d);
        Decoder dec;
        const auto s = dec.push(d, 0);
        ASSERT_FALSE(s.ok()) << pu << " " << pv;
        EXPECT_NE(s.error().message.find("period"), std::string::npos) << s.error().message;
        EXPECT_EQ(dec.counters().malformed, 1u);
    }
    // The flag on an ordinary fragment.
    {
        Datagram d = dgrams[1][0];
        ASSERT_EQ(parse_header(d)->flags & flags::keyframe, 0);
        d[6] |= flags::periodic;
        fix_crc(d);
        Decoder dec;
        for (const auto& k : dgrams[0])
            EXPECT_TRUE(dec.push(k, 0).ok());
        const auto s = dec.push(d, 0);
        ASSERT_FALSE(s.ok());
        EXPECT_NE(s.error().message.find("periodic flag"), std::string::npos) << s.error().message;
        EXPECT_EQ(dec.counters().malformed, 1u);
    }
    // Fragments of one topology that disagree on the period: within a frame, and in the next
    // keyframe of the same topology id.
    for (size_t frame : {0u, 2u}) {
        Datagram d = dgrams[frame][1];
        const size_t off1 = kHeaderBytes + 4;  // fragment 1: no metadata block
        ASSERT_EQ(d[off1], kAround);
        d[off1] = kAround + 1;
        fix_crc(d);
        Decoder dec;
        EXPECT_TRUE(dec.push(dgrams[0][0], 0).ok());
        const auto s = dec.push(d, 0);
        ASSERT_FALSE(s.ok());
        EXPECT_NE(s.error().message.find("disagrees"), std::string::npos) << s.error().message;
        EXPECT_EQ(dec.counters().malformed, 1u);
    }
    // A keyframe fragment without the flag among periodic ones of the same frame.
    {
        Datagram d = dgrams[0][1];
        d[6] &= uint8_t(~flags::periodic);
        d.erase(d.begin() + long(kHeaderBytes + 4), d.begin() + long(kHeaderBytes + 8));
        const uint16_t pb = uint16_t(d.size() - kHeaderBytes);
        d[50] = uint8_t(pb), d[51] = uint8_t(pb >> 8);
        fix_crc(d);
        Decoder dec;
        EXPECT_TRUE(dec.push(dgrams[0][0], 0).ok());
        EXPECT_FALSE(dec.push(d, 0).ok());
        EXPECT_EQ(dec.counters().malformed, 1u);
    }
}

TEST(Wire, EncoderChecksThePeriodAndAChangeOfPeriodIsANewTopology) {
    auto enc = Encoder::create({kStream, 1400, 60});
    ASSERT_TRUE(enc.ok());
    const auto open = sleeve_topology({0, 0});
    ASSERT_TRUE(enc->encode(sleeve_frame(0, open), {}).ok());
    EXPECT_EQ(enc->topology_id(), 1u);
    // The same grid closed on itself: other faces, a new topology and a keyframe.
    auto d = enc->encode(sleeve_frame(1, sleeve_topology()), {});
    ASSERT_TRUE(d.ok());
    EXPECT_EQ(enc->topology_id(), 2u);
    EXPECT_NE(parse_header((*d)[0])->flags & flags::keyframe, 0);
    EXPECT_NE(parse_header((*d)[0])->flags & flags::periodic, 0);
    ASSERT_TRUE(enc->encode(sleeve_frame(2, sleeve_topology()), {}).ok());
    EXPECT_EQ(enc->topology_id(), 2u);  // the same grid and period in a new object
    auto o = enc->encode(sleeve_frame(3, open), {});
    ASSERT_TRUE(o.ok());
    EXPECT_EQ(enc->topology_id(), 3u);
    EXPECT_EQ(parse_header((*o)[0])->flags & flags::periodic, 0);

    auto refused = [&](core::MeshTopology t, const std::string& why) {
        auto e = Encoder::create({kStream, 1400, 60});
        auto r = e->encode(sleeve_frame(0, std::make_shared<const core::MeshTopology>(t)), {});
        ASSERT_FALSE(r.ok()) << why;
        EXPECT_NE(r.error().message.find(why), std::string::npos) << r.error().message;
    };
    core::MeshTopology t = *sleeve_topology();
    t.period = {2, 0};  // below kMinGridPeriod: not a period
    refused(t, "period");
    t.period = {kAround, -1};
    refused(t, "period");
    t = *sleeve_topology();
    t.quads = open->quads;  // the seam's faces missing
    refused(t, "quads");
    t = *open;
    t.quads = sleeve_topology()->quads;  // seam faces without a period
    refused(t, "quads");
    // (12, 0) is the corner (0, 0) on a sleeve 12 around.
    t = *sleeve_topology();
    t.grid_uv[1] = {kAround, 0};
    t = core::MeshTopology::from_grid(t.grid_uv, t.period);
    refused(t, "repeats");
}

}  // namespace
}  // namespace skincap::net
