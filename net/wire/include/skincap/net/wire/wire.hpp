// SPDX-License-Identifier: Apache-2.0
// The skincap wire format (docs/wire-format.md, the one spec): mesh frames cut into self-contained
// UDP datagrams, announce/keep-alive packets, and the receiver's reassembly under loss. Pure codec:
// no sockets, no clocks (callers pass the times), errors as values.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::net {

// Protocol constants (spec, "Header"). A receiver accepts only kProtocolVersion.
constexpr uint32_t kMagic = 0x50434B53;  // bytes 'S' 'K' 'C' 'P' on the wire (little-endian u32)
constexpr uint8_t kProtocolVersion = 1;
constexpr size_t kHeaderBytes = 56;
constexpr size_t kMetaBytes = 56;                 // the frame metadata block carried by fragment 0
constexpr size_t kDefaultMaxPayloadBytes = 1400;  // UDP payload: no IP fragmentation on Ethernet
constexpr size_t kMinMaxPayloadBytes = 256;
constexpr size_t kMaxPayloadBytesLimit = 65507;  // largest UDP payload over IPv4
constexpr uint32_t kMaxVertices = 1u << 20;      // per topology: bounds a receiver's memory
// Positions travel as integers in steps of 1/32 mm (spec, "Quantisation"): decoding error at most
// half a step, 1/64 mm.
constexpr int kQuantShift = 5;
constexpr double kQuantStepMm = 1.0 / (1 << kQuantShift);

enum class PacketType : uint8_t { frame = 1, announce = 2 };

namespace flags {
constexpr uint8_t keyframe = 0x01;  // payload carries the topology (grid coordinates) of its range
constexpr uint8_t meta = 0x02;      // payload starts with the frame metadata block (fragment 0)
// Keyframes of a topology closed on itself (core::MeshTopology::period, a sleeve's seam): the
// payload carries period_u and period_v after total_vertices. Never on an ordinary fragment.
constexpr uint8_t periodic = 0x04;
}  // namespace flags
// A periodic keyframe's period per axis: 0 (open) or kMinWirePeriod..kMaxWirePeriod, not both 0.
constexpr int kMinWirePeriod = core::kMinGridPeriod;
constexpr int kMaxWirePeriod = 32767;  // grid coordinates are int16

// The fixed 56-byte header of every datagram, decoded.
struct Header {
    uint8_t version = kProtocolVersion;
    PacketType type = PacketType::frame;
    uint8_t flags = 0;
    uint32_t stream_id = 0;    // random per session of the box: tells streams apart
    uint32_t topology_id = 0;  // increments whenever the mesh topology changes
    uint64_t frame_id = 0;     // core::MeshFrame::frame_index (announce: latest frame sent)
    int64_t capture_ns = 0;    // mid-exposure [ns, box clock]
    int64_t transmit_ns = 0;   // stamped just before sending [ns, box clock]
    uint16_t fragment_index = 0;
    uint16_t fragment_count = 1;
    uint32_t first_vertex = 0;  // this fragment carries vertices [first_vertex, +vertex_count)
    uint16_t vertex_count = 0;
    uint16_t payload_bytes = 0;  // bytes after the header
    uint32_t crc32c = 0;         // CRC-32C of header (this field as 0) and payload
};

// Parses and checks the header of a datagram (size, magic, version, payload length, checksum). The
// tools and the dissector test use it; Decoder::push does the same checks.
Result<Header> parse_header(std::span<const uint8_t> datagram);

// Per-frame metadata from the box beside core::FrameReport (which travels too: counts per state,
// mu and sigma). Health counters are cumulative since the box's pipeline started.
struct FrameHealth {
    int64_t processing_latency_ns = 0;  // capture (mid-exposure) to mesh ready [ns]
    uint32_t dropped_frames = 0;        // camera frames dropped (queue overflow, errors)
    uint32_t unpaired_frames = 0;       // frames the pairing could not match to the other camera
    uint32_t late_triggers = 0;         // trigger edges later than their schedule
    uint32_t failed_sends = 0;          // datagrams the transport failed to send
    bool operator==(const FrameHealth&) const = default;
};

struct EncoderConfig {
    uint32_t stream_id = 0;                              // non-zero; random per session
    size_t max_payload_bytes = kDefaultMaxPayloadBytes;  // whole datagram (UDP payload) size limit
    uint32_t keyframe_interval = 60;                     // frames; a keyframe every N frames (>= 1)
};

// Cuts mesh frames into datagrams. Keyframes (the first frame, every keyframe_interval frames, on a
// topology change, or after force_keyframe) carry the grid coordinates as well; every datagram
// decodes on its own given the topology.
class Encoder {
  public:
    static Result<Encoder> create(const EncoderConfig& config);

    // Datagrams for one frame, in fragment order, each <= max_payload_bytes, transmit_ns 0 (stamp
    // with stamp_transmit). Fails (naming the vertex or field) on a frame without topology, sizes
    // that disagree, a non-finite or out-of-range position, a grid outside int16, or a period
    // outside 0 and [kMinWirePeriod, kMaxWirePeriod].
    Result<std::vector<std::vector<uint8_t>>> encode(const core::MeshFrame& frame,
                                                     const FrameHealth& meta);

    void force_keyframe() { force_key_ = true; }
    const EncoderConfig& config() const { return config_; }
    uint32_t topology_id() const { return topology_id_; }
    uint64_t last_frame_id() const { return last_frame_id_; }

  private:
    explicit Encoder(const EncoderConfig& config) : config_(config) {}
    EncoderConfig config_;
    std::shared_ptr<const core::MeshTopology> topology_;  // the one keyframes last sent
    uint32_t topology_id_ = 0;
    uint32_t frames_since_key_ = 0;
    uint64_t last_frame_id_ = 0;
    bool force_key_ = true;
};

// Writes the transmit time into an encoded datagram (frame or announce) and fixes its checksum:
// the transport calls it just before sending. Fails if the bytes are no valid skincap datagram.
Status stamp_transmit(std::span<uint8_t> datagram, int64_t transmit_ns);

// Announce / keep-alive: sent about once a second (and before the first keyframe) so a receiver
// finds a box and knows its stream before a keyframe arrives.
struct Announce {
    uint32_t stream_id = 0;
    std::string box_name;  // UTF-8, at most 64 bytes
    uint8_t protocol_version = kProtocolVersion;
    uint32_t frame_rate_mhz = 0;  // camera frame rate [mHz], 60 fps = 60000
    uint32_t vertex_count = 0;    // of the current topology
    uint32_t topology_id = 0;
    uint16_t keyframe_interval = 0;  // [frames]
    uint16_t max_payload_bytes = 0;
    uint64_t last_frame_id = 0;  // latest frame sent (0 before the first)
    int64_t transmit_ns = 0;     // filled in by the decoder from the header
    bool operator==(const Announce&) const = default;
};
Result<std::vector<uint8_t>> encode_announce(const Announce& announce);

// One frame out of the reassembler: complete, or partial (vertices of fragments that did not arrive
// or failed to decode are state lost, at their last known position, 0 if never known).
struct DecodedFrame {
    core::MeshFrame mesh;  // topology, pos_mm, state; report from the metadata (fragment 0)
    FrameHealth meta;      // valid when meta_received
    bool meta_received = false;
    bool keyframe = false;
    uint32_t stream_id = 0;
    uint32_t topology_id = 0;
    uint64_t frame_id = 0;
    int64_t capture_ns = 0;
    int64_t transmit_ns = 0;              // earliest transmit stamp among the fragments received
    int64_t receive_ns = 0;               // receive time of the last fragment received
    std::vector<bool> fragment_received;  // per fragment index
    size_t vertices_lost_in_transit = 0;  // vertices set to lost by the receiver
    bool complete() const;
};

struct DecoderConfig {
    uint32_t stream_id = 0;  // accept only this stream; 0: lock onto the first valid stream seen
    // A partial frame is flushed once a frame this many ids newer has had a datagram, or
    // partial_timeout_ns after its first datagram (checked on every push), or by flush().
    uint32_t reorder_window_frames = 3;
    int64_t partial_timeout_ns = 100'000'000;
};

struct DecoderCounters {
    uint64_t datagrams = 0;     // every push
    uint64_t datagrams_ok = 0;  // accepted frame fragments and announces
    uint64_t announces = 0;
    uint64_t truncated = 0;    // shorter than the header or its payload length (or longer)
    uint64_t bad_magic = 0;    // not skincap
    uint64_t bad_version = 0;  // skincap, another protocol version
    uint64_t bad_checksum = 0;
    uint64_t foreign_stream = 0;  // another stream id
    uint64_t malformed = 0;       // valid checksum but fields or bitstream inconsistent
    uint64_t duplicates = 0;      // fragment already received
    uint64_t late = 0;            // fragment of a frame already flushed
    uint64_t frames_complete = 0;
    uint64_t frames_partial = 0;
    uint64_t frames_lost = 0;         // frame ids skipped with no datagram at all
    uint64_t frames_no_topology = 0;  // dropped: their topology never arrived complete
    uint64_t fragments_lost = 0;      // missing fragments of partial frames
    uint64_t vertices_lost = 0;       // vertices set to lost by the receiver
    bool operator==(const DecoderCounters&) const = default;
};

// Reassembles frames from datagrams arriving lost, reordered, duplicated, late, truncated or
// corrupted. Never outputs a corrupted vertex: a fragment is used only if its checksum and its
// whole bitstream check out. Frames come out complete as soon as their last fragment arrives,
// partial when flushed (see DecoderConfig); so frames can come out of id order under reordering.
class Decoder {
  public:
    explicit Decoder(const DecoderConfig& config = {});
    ~Decoder();
    Decoder(Decoder&&) noexcept;
    Decoder& operator=(Decoder&&) noexcept;

    // Feeds one datagram received at receive_ns [ns, receiver clock]. Bad datagrams are counted and
    // dropped (the returned Status says why); completed or flushed frames queue for pop_frame().
    Status push(std::span<const uint8_t> datagram, int64_t receive_ns);

    // Flushes every pending frame (partial or not), e.g. at the end of a stream.
    void flush();

    std::optional<DecodedFrame> pop_frame();
    std::optional<Announce> pop_announce();
    // The latest announce of the accepted stream, if any.
    const std::optional<Announce>& last_announce() const;
    uint32_t stream_id() const;  // the stream accepted (0 before locking onto one)
    const DecoderCounters& counters() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace skincap::net
