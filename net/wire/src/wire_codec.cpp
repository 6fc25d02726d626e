// SPDX-License-Identifier: Apache-2.0
// The wire format's fields and vertex bitstream (docs/wire-format.md), shared by both ends.
#include <algorithm>
#include <bit>
#include <string>

#include "skincap/net/wire/crc32c.hpp"
#include "wire_internal.hpp"

namespace skincap::net {
namespace detail {

void write_header(uint8_t* p, const Header& h) {
    put_u32(p + 0, kMagic);
    p[4] = h.version;
    p[5] = static_cast<uint8_t>(h.type);
    p[6] = h.flags;
    p[7] = 0;  // reserved
    put_u32(p + 8, h.stream_id);
    put_u32(p + 12, h.topology_id);
    put_u64(p + 16, h.frame_id);
    put_u64(p + 24, uint64_t(h.capture_ns));
    put_u64(p + 32, uint64_t(h.transmit_ns));
    put_u16(p + 40, h.fragment_index);
    put_u16(p + 42, h.fragment_count);
    put_u32(p + 44, h.first_vertex);
    put_u16(p + 48, h.vertex_count);
    put_u16(p + 50, h.payload_bytes);
    put_u32(p + kOffCrc, h.crc32c);
}

Header read_header_fields(const uint8_t* p) {
    Header h;
    h.version = p[4];
    h.type = static_cast<PacketType>(p[5]);
    h.flags = p[6];
    h.stream_id = get_u32(p + 8);
    h.topology_id = get_u32(p + 12);
    h.frame_id = get_u64(p + 16);
    h.capture_ns = int64_t(get_u64(p + 24));
    h.transmit_ns = int64_t(get_u64(p + 32));
    h.fragment_index = get_u16(p + 40);
    h.fragment_count = get_u16(p + 42);
    h.first_vertex = get_u32(p + 44);
    h.vertex_count = get_u16(p + 48);
    h.payload_bytes = get_u16(p + 50);
    h.crc32c = get_u32(p + kOffCrc);
    return h;
}

uint32_t datagram_crc(std::span<const uint8_t> d) {
    static constexpr uint8_t kZero[4] = {0, 0, 0, 0};
    uint32_t c = crc32c_update(0, d.first(kOffCrc));
    c = crc32c_update(c, kZero);
    return crc32c_update(c, d.subspan(kOffCrc + 4));
}

HeaderFault check_header(std::span<const uint8_t> d, Header& h) {
    if (d.size() < kHeaderBytes)
        return HeaderFault::truncated;
    if (get_u32(d.data()) != kMagic)
        return HeaderFault::bad_magic;
    // Version before anything else: another version may lay out the rest differently.
    if (d[4] != kProtocolVersion)
        return HeaderFault::bad_version;
    h = read_header_fields(d.data());
    if (d.size() != kHeaderBytes + h.payload_bytes)
        return HeaderFault::truncated;
    if (datagram_crc(d) != h.crc32c)
        return HeaderFault::bad_checksum;
    if (h.type != PacketType::frame && h.type != PacketType::announce)
        return HeaderFault::malformed;
    if (h.fragment_count == 0 || h.fragment_index >= h.fragment_count)
        return HeaderFault::malformed;
    if (h.type == PacketType::announce && (h.fragment_count != 1 || h.vertex_count != 0))
        return HeaderFault::malformed;
    if (uint64_t(h.first_vertex) + h.vertex_count > 0xFFFFFFFFull)
        return HeaderFault::malformed;
    return HeaderFault::none;
}

void write_meta(uint8_t* p, const core::FrameReport& r, const FrameHealth& m) {
    for (int i = 0; i < 4; ++i)
        put_u32(p + 4 * i, r.state_counts[size_t(i)]);
    put_f64(p + 16, r.edge_mean_mm);
    put_f64(p + 24, r.edge_sigma_mm);
    put_u64(p + 32, uint64_t(m.processing_latency_ns));
    put_u32(p + 40, m.dropped_frames);
    put_u32(p + 44, m.unpaired_frames);
    put_u32(p + 48, m.late_triggers);
    put_u32(p + 52, m.failed_sends);
}

void read_meta(const uint8_t* p, core::FrameReport& r, FrameHealth& m) {
    for (int i = 0; i < 4; ++i)
        r.state_counts[size_t(i)] = get_u32(p + 4 * i);
    r.edge_mean_mm = get_f64(p + 16);
    r.edge_sigma_mm = get_f64(p + 24);
    m.processing_latency_ns = int64_t(get_u64(p + 32));
    m.dropped_frames = get_u32(p + 40);
    m.unpaired_frames = get_u32(p + 44);
    m.late_triggers = get_u32(p + 48);
    m.failed_sends = get_u32(p + 52);
}

void put_eg(BitWriter& w, uint32_t v) {
    const uint32_t x = v + 1;  // v < 2^31
    const int n = std::bit_width(x);
    w.put(0, n - 1);
    w.put(x, n);
}

bool get_eg(BitReader& r, uint32_t& v) {
    int zeros = 0;
    while (r.bit() == 0) {
        if (r.overrun() || ++zeros > 31)
            return false;
    }
    const uint32_t x = (1u << zeros) | r.get(zeros);
    v = x - 1;
    return !r.overrun();
}

void put_rice(BitWriter& w, RiceContext& c, uint32_t z) {
    const int k = c.k();
    const uint64_t q = uint64_t(z) >> k;
    if (q < kRiceEscape) {
        w.put_ones(int(q));
        w.put(0, 1);
        w.put(z & ((1u << k) - 1), k);
    } else {
        w.put_ones(int(kRiceEscape));
        w.put(z, 32);
    }
    c.update(z);
}

bool get_rice(BitReader& r, RiceContext& c, uint32_t& z) {
    const int k = c.k();
    uint32_t q = 0;
    while (q < kRiceEscape && r.bit() == 1)
        ++q;
    if (q == kRiceEscape)
        z = r.get(32);
    else
        z = (q << k) | r.get(k);
    if (r.overrun())
        return false;
    c.update(z);
    return true;
}

namespace {
uint64_t pack_uv(int u, int v) {
    // +1 so that no valid key is 0 (the empty slot).
    return ((uint64_t(uint32_t(u)) << 32) | uint32_t(v)) + 1;
}
uint64_t hash_key(uint64_t k) {
    return (k * 0x9E3779B97F4A7C15ull) >> 20;
}
int32_t clamp_q(int64_t v) {
    return int32_t(std::clamp<int64_t>(v, -kQMax, kQMax));
}
}  // namespace

void FragmentPredictor::reset(size_t expected) {
    size_t cap = 16;
    while (cap < 2 * expected + 2)
        cap <<= 1;
    keys_.assign(cap, 0);
    idx_.assign(cap, -1);
    mask_ = cap - 1;
    q_.clear();
}

int FragmentPredictor::find(int u, int v) const {
    const uint64_t k = pack_uv(u, v);
    for (size_t s = hash_key(k) & mask_;; s = (s + 1) & mask_) {
        if (keys_[s] == 0)
            return -1;
        if (keys_[s] == k)
            return idx_[s];
    }
}

void FragmentPredictor::add(cv::Point2i uv, const QPos& q) {
    if (2 * (q_.size() + 1) > keys_.size()) {  // grow (the decoder may meet more than expected)
        std::vector<uint64_t> keys = std::move(keys_);
        std::vector<int32_t> idx = std::move(idx_);
        keys_.assign(keys.size() * 2, 0);
        idx_.assign(keys.size() * 2, -1);
        mask_ = keys_.size() - 1;
        for (size_t i = 0; i < keys.size(); ++i) {
            if (keys[i] == 0)
                continue;
            size_t s = hash_key(keys[i]) & mask_;
            while (keys_[s] != 0)
                s = (s + 1) & mask_;
            keys_[s] = keys[i];
            idx_[s] = idx[i];
        }
    }
    const uint64_t k = pack_uv(uv.x, uv.y);
    size_t s = hash_key(k) & mask_;
    while (keys_[s] != 0 && keys_[s] != k)
        s = (s + 1) & mask_;
    keys_[s] = k;  // a repeated (u, v) points at its latest vertex
    idx_[s] = int32_t(q_.size());
    q_.push_back(q);
}

PredClass FragmentPredictor::predict(cv::Point2i uv, QPos& p) const {
    if (q_.empty()) {
        p = QPos{};
        return kNone;
    }
    const int u = uv.x, v = uv.y;
    const int a = find(u, v - 1), b = find(u - 1, v);
    if (a >= 0 && b >= 0) {
        const int c = find(u - 1, v - 1);
        if (c >= 0) {
            for (int i = 0; i < 3; ++i)
                p.c[size_t(i)] = clamp_q(int64_t(q_[size_t(a)].c[size_t(i)]) +
                                         q_[size_t(b)].c[size_t(i)] - q_[size_t(c)].c[size_t(i)]);
            return kParallelogram;
        }
    }
    for (const auto& [n1, n2] : {std::pair{a, find(u, v - 2)}, std::pair{b, find(u - 2, v)}}) {
        if (n1 >= 0 && n2 >= 0) {
            for (int i = 0; i < 3; ++i)
                p.c[size_t(i)] =
                    clamp_q(2 * int64_t(q_[size_t(n1)].c[size_t(i)]) - q_[size_t(n2)].c[size_t(i)]);
            return kLinear;
        }
    }
    if (a >= 0 || b >= 0) {
        p = q_[size_t(a >= 0 ? a : b)];
        return kCopy;
    }
    p = q_.back();
    return kPrevious;
}

void encode_vertex(BitWriter& w, VertexCoder& vc, bool with_grid, cv::Point2i uv, uint8_t state,
                   const QPos& q) {
    if (with_grid) {
        if (vc.coded == 0) {
            w.put(uint16_t(int16_t(uv.x)), 16);
            w.put(uint16_t(int16_t(uv.y)), 16);
            vc.row_v0 = uv.y;
        } else if (uv.x == vc.prev_uv.x) {
            w.put(0, 1);
            put_eg(w, zigzag(int64_t(uv.y) - vc.prev_uv.y - 1));
        } else {
            w.put(1, 1);
            put_eg(w, zigzag(int64_t(uv.x) - vc.prev_uv.x - 1));
            put_eg(w, zigzag(int64_t(uv.y) - vc.row_v0));
            vc.row_v0 = uv.y;
        }
    }
    if (state == vc.prev_state) {
        w.put(0, 1);
    } else {
        w.put(1, 1);
        w.put(state, 2);
    }
    QPos p;
    const PredClass cls = vc.pred.predict(uv, p);
    for (size_t i = 0; i < 3; ++i) {
        if (cls == kNone)
            w.put(uint32_t(q.c[i]), 32);
        else
            put_rice(w, vc.rice[size_t(cls)][i], zigzag(int64_t(q.c[i]) - p.c[i]));
    }
    vc.pred.add(uv, q);
    vc.prev_uv = uv;
    vc.prev_state = state;
    ++vc.coded;
}

bool decode_vertex(BitReader& r, VertexCoder& vc, bool with_grid, cv::Point2i& uv, uint8_t& state,
                   QPos& q) {
    if (with_grid) {
        uint32_t a = 0, b = 0;
        int64_t u = 0, v = 0;
        if (vc.coded == 0) {
            u = int16_t(uint16_t(r.get(16)));
            v = int16_t(uint16_t(r.get(16)));
            vc.row_v0 = int(v);
        } else if (r.bit() == 0) {
            if (!get_eg(r, a))
                return false;
            u = vc.prev_uv.x;
            v = int64_t(vc.prev_uv.y) + 1 + unzigzag(a);
        } else {
            if (!get_eg(r, a) || !get_eg(r, b))
                return false;
            u = int64_t(vc.prev_uv.x) + 1 + unzigzag(a);
            v = int64_t(vc.row_v0) + unzigzag(b);
            vc.row_v0 = int(std::clamp<int64_t>(v, INT16_MIN, INT16_MAX));
        }
        if (u < INT16_MIN || u > INT16_MAX || v < INT16_MIN || v > INT16_MAX)
            return false;
        uv = {int(u), int(v)};
    }
    state = r.bit() == 0 ? vc.prev_state : uint8_t(r.get(2));
    QPos p;
    const PredClass cls = vc.pred.predict(uv, p);
    for (size_t i = 0; i < 3; ++i) {
        int64_t x = 0;
        if (cls == kNone) {
            x = int32_t(r.get(32));
        } else {
            uint32_t z = 0;
            if (!get_rice(r, vc.rice[size_t(cls)][i], z))
                return false;
            x = int64_t(p.c[i]) + unzigzag(z);
        }
        if (x < -kQMax || x > kQMax)
            return false;
        q.c[i] = int32_t(x);
    }
    if (r.overrun())
        return false;
    vc.pred.add(uv, q);
    vc.prev_uv = uv;
    vc.prev_state = state;
    ++vc.coded;
    return true;
}

Status decode_fragment(const Header& h, std::span<const uint8_t> payload,
                       std::span<const cv::Point2i> uv_range, FragmentContent& out) {
    const std::string where =
        "frame " + std::to_string(h.frame_id) + " fragment " + std::to_string(h.fragment_index);
    size_t off = 0;
    out.has_meta = (h.flags & flags::meta) != 0;
    if (out.has_meta) {
        if (payload.size() < kMetaBytes)
            return make_error(Errc::parse_error, where + ": metadata block truncated");
        read_meta(payload.data(), out.report, out.meta);
        off += kMetaBytes;
    }
    const bool key = (h.flags & flags::keyframe) != 0;
    if (key) {
        if (payload.size() < off + 4)
            return make_error(Errc::parse_error, where + ": total_vertices truncated");
        out.total_vertices = get_u32(payload.data() + off);
        off += 4;
        if (out.total_vertices > kMaxVertices)
            return make_error(Errc::parse_error, where + ": total_vertices above the limit");
        if (h.flags & flags::periodic) {
            if (payload.size() < off + 4)
                return make_error(Errc::parse_error, where + ": period_u/period_v truncated");
            out.period = {get_u16(payload.data() + off), get_u16(payload.data() + off + 2)};
            off += 4;
            auto valid = [](int p) { return core::grid_period_ok(p, kMaxWirePeriod); };
            if (!valid(out.period.x) || !valid(out.period.y) || out.period == cv::Point2i(0, 0))
                return make_error(Errc::parse_error,
                                  where + ": period (" + std::to_string(out.period.x) + ", " +
                                      std::to_string(out.period.y) +
                                      ") invalid: each 0 or 3..32767, not both 0");
        }
        if (uint64_t(h.first_vertex) + h.vertex_count > out.total_vertices)
            return make_error(Errc::parse_error, where + ": vertex range beyond total_vertices");
    } else if (h.flags & flags::periodic) {
        return make_error(
            Errc::parse_error,
            where + ": periodic flag on a fragment without topology (not a keyframe)");
    } else if (uv_range.size() != h.vertex_count) {
        return make_error(Errc::internal, where + ": grid coordinates of the range missing");
    }
    const size_t n = h.vertex_count;
    out.uv.resize(n);
    out.q.resize(n);
    out.state.resize(n);
    BitReader r(payload.subspan(off));
    VertexCoder vc;
    vc.reset(n);
    for (size_t i = 0; i < n; ++i) {
        if (!key)
            out.uv[i] = uv_range[i];
        if (!decode_vertex(r, vc, key, out.uv[i], out.state[i], out.q[i]))
            return make_error(
                Errc::parse_error,
                where + ": vertex " + std::to_string(h.first_vertex + i) + " bitstream invalid");
    }
    // Exactly the padding to the next byte may follow, as zero bits.
    const size_t end = (r.bit_pos() + 7) / 8 * 8;
    if (end != r.size_bits() || r.get(int(end - r.bit_pos())) != 0)
        return make_error(Errc::parse_error, where + ": bytes after the last vertex");
    return {};
}

}  // namespace detail

Result<Header> parse_header(std::span<const uint8_t> datagram) {
    Header h;
    switch (detail::check_header(datagram, h)) {
        case detail::HeaderFault::none:
            return h;
        case detail::HeaderFault::truncated:
            return make_error(Errc::parse_error, "datagram: truncated (size " +
                                                     std::to_string(datagram.size()) +
                                                     " disagrees with payload_bytes)");
        case detail::HeaderFault::bad_magic:
            return make_error(Errc::parse_error, "datagram: magic is not SKCP");
        case detail::HeaderFault::bad_version:
            return make_error(Errc::not_supported, "datagram: protocol version " +
                                                       std::to_string(datagram[4]) +
                                                       " (this receiver speaks " +
                                                       std::to_string(kProtocolVersion) + ")");
        case detail::HeaderFault::bad_checksum:
            return make_error(Errc::parse_error, "datagram: crc32c mismatch");
        case detail::HeaderFault::malformed:
            break;
    }
    return make_error(Errc::parse_error,
                      "datagram: header fields inconsistent (type, fragment index/count)");
}

Status stamp_transmit(std::span<uint8_t> datagram, int64_t transmit_ns) {
    auto h = parse_header(datagram);
    if (!h.ok())
        return h.error();
    detail::put_u64(datagram.data() + 32, uint64_t(transmit_ns));
    detail::put_u32(datagram.data() + detail::kOffCrc, detail::datagram_crc(datagram));
    return {};
}

Result<std::vector<uint8_t>> encode_announce(const Announce& a) {
    if (a.stream_id == 0)
        return make_error(Errc::invalid_argument, "announce: stream_id must be non-zero");
    if (a.box_name.size() > 64)
        return make_error(Errc::invalid_argument, "announce: box_name longer than 64 bytes");
    std::vector<uint8_t> d(kHeaderBytes + 13 + a.box_name.size());
    uint8_t* p = d.data() + kHeaderBytes;
    detail::put_u16(p + 0, a.keyframe_interval);
    detail::put_u16(p + 2, a.max_payload_bytes);
    detail::put_u32(p + 4, a.frame_rate_mhz);
    detail::put_u32(p + 8, a.vertex_count);
    p[12] = uint8_t(a.box_name.size());
    std::copy(a.box_name.begin(), a.box_name.end(), p + 13);
    Header h;
    h.type = PacketType::announce;
    h.stream_id = a.stream_id;
    h.topology_id = a.topology_id;
    h.frame_id = a.last_frame_id;
    h.transmit_ns = a.transmit_ns;
    h.payload_bytes = uint16_t(d.size() - kHeaderBytes);
    detail::write_header(d.data(), h);
    detail::put_u32(d.data() + detail::kOffCrc, detail::datagram_crc(d));
    return d;
}

}  // namespace skincap::net
