// SPDX-License-Identifier: Apache-2.0
// Decoder: reassembly under loss, reordering, duplication and late datagrams
// (docs/wire-format.md, "Receiver").
#include <algorithm>
#include <deque>
#include <map>
#include <set>
#include <string>
#include <utility>

#include "wire_internal.hpp"

namespace skincap::net {

bool DecodedFrame::complete() const {
    return vertices_lost_in_transit == 0 &&
           std::all_of(fragment_received.begin(), fragment_received.end(),
                       [](bool b) { return b; });
}

namespace {

constexpr size_t kTopologiesKept = 4;      // topology ids remembered (newest)
constexpr size_t kClosedFramesKept = 256;  // closed frame ids remembered to tell duplicates

struct Topo {
    uint32_t total = 0;
    cv::Point2i period{0, 0};  // every keyframe fragment of the id carries the same
    std::vector<cv::Point2i> uv;
    std::vector<uint8_t> known;
    size_t n_known = 0;
    bool bad = false;                                // grid coordinates repeat: unusable
    std::shared_ptr<const core::MeshTopology> mesh;  // once every vertex is known
    std::vector<cv::Point3f> last_pos;               // last position received per vertex
    bool range_known(uint32_t first, uint32_t count) const {
        for (uint32_t i = first; i < first + count; ++i)
            if (!known[i])
                return false;
        return true;
    }
};

struct Frag {
    Header h;
    std::vector<uint8_t> payload;  // kept until decoded (ordinary fragment before its topology)
    bool decoded = false;
    detail::FragmentContent content;
};

struct Pending {
    Header h;  // of the first fragment received
    std::vector<std::optional<Frag>> frags;
    size_t received = 0;
    int64_t first_rx = 0, last_rx = 0;
    int64_t min_tx = 0;
};

}  // namespace

struct Decoder::Impl {
    DecoderConfig config;
    DecoderCounters c;
    uint32_t stream = 0;
    std::optional<Announce> last_announce;
    std::deque<DecodedFrame> frames;
    std::deque<Announce> announces;
    std::map<uint32_t, Topo> topos;
    std::map<uint64_t, Pending> pending;
    std::map<uint64_t, std::vector<bool>> closed;  // recently emitted: fragments received
    bool started = false;
    uint64_t closed_below = 0;  // every frame id below is closed (emitted or lost)
    uint64_t highest = 0;
    uint64_t lowest_seen = 0;  // ids below were never part of this receiver's stream: not lost

    Status reject(uint64_t& counter, Errc code, std::string msg) {
        ++counter;
        return make_error(code, std::move(msg));
    }

    Topo* topo_for(uint32_t id) {
        auto it = topos.find(id);
        return it == topos.end() ? nullptr : &it->second;
    }

    // Takes in the grid coordinates of a keyframe fragment. False: they contradict what is known.
    bool learn_topology(const Header& h, const detail::FragmentContent& fc) {
        auto [it, fresh] = topos.try_emplace(h.topology_id);
        Topo& t = it->second;
        if (fresh) {
            t.total = fc.total_vertices;
            t.period = fc.period;
            t.uv.assign(t.total, {0, 0});
            t.known.assign(t.total, 0);
            t.last_pos.assign(t.total, {0, 0, 0});
            while (topos.size() > kTopologiesKept)
                topos.erase(topos.begin());
            if (!topo_for(h.topology_id))
                return false;  // an old id, already forgotten
        } else if (t.total != fc.total_vertices || t.period != fc.period) {
            return false;
        }
        for (size_t i = 0; i < fc.uv.size(); ++i) {
            const size_t v = h.first_vertex + i;
            if (t.known[v]) {
                if (t.uv[v] != fc.uv[i])
                    return false;
                continue;
            }
            t.uv[v] = fc.uv[i];
            t.known[v] = 1;
            ++t.n_known;
        }
        if (t.n_known == t.total && !t.mesh && !t.bad) {
            // Corners repeat where their coordinates do, wrapped on a periodic axis.
            std::set<std::pair<int, int>> seen;
            for (const auto& g : t.uv) {
                const cv::Point2i w = core::MeshTopology::wrapped(g, t.period);
                if (!seen.emplace(w.x, w.y).second)
                    t.bad = true;
            }
            if (!t.bad)
                t.mesh = std::make_shared<const core::MeshTopology>(
                    core::MeshTopology::from_grid(t.uv, t.period));
        }
        return true;
    }

    // Decodes an ordinary fragment once its range's grid coordinates are known.
    bool try_decode(Frag& f, bool& failed) {
        failed = false;
        if (f.decoded)
            return true;
        Topo* t = topo_for(f.h.topology_id);
        if (t && uint64_t(f.h.first_vertex) + f.h.vertex_count > t->total) {
            failed = true;  // a range the topology does not have
            return false;
        }
        if (!t || !t->range_known(f.h.first_vertex, f.h.vertex_count))
            return false;
        auto s = detail::decode_fragment(
            f.h, f.payload,
            std::span<const cv::Point2i>(t->uv).subspan(f.h.first_vertex, f.h.vertex_count),
            f.content);
        if (!s.ok()) {
            failed = true;
            return false;
        }
        f.decoded = true;
        f.payload = {};
        return true;
    }

    void remember_closed(uint64_t id, std::vector<bool> got) {
        closed[id] = std::move(got);
        while (closed.size() > kClosedFramesKept)
            closed.erase(closed.begin());
    }

    void emit(uint64_t id, Pending& p) {
        std::vector<bool> got(p.frags.size(), false);
        for (size_t i = 0; i < p.frags.size(); ++i)
            got[i] = p.frags[i].has_value();
        remember_closed(id, got);

        Topo* t = topo_for(p.h.topology_id);
        if (!t || !t->mesh) {
            ++c.frames_no_topology;
            return;
        }
        DecodedFrame out;
        out.keyframe = (p.h.flags & flags::keyframe) != 0;
        out.stream_id = p.h.stream_id;
        out.topology_id = p.h.topology_id;
        out.frame_id = id;
        out.capture_ns = p.h.capture_ns;
        out.transmit_ns = p.min_tx;
        out.receive_ns = p.last_rx;
        out.fragment_received.assign(p.frags.size(), false);
        core::MeshFrame& m = out.mesh;
        m.frame_index = id;
        m.capture_ns = p.h.capture_ns;
        m.topology = t->mesh;
        m.pos_mm = t->last_pos;
        m.state.assign(t->total, core::VertexState::lost);
        std::vector<uint8_t> covered(t->total, 0);
        for (size_t i = 0; i < p.frags.size(); ++i) {
            if (!p.frags[i])
                continue;
            Frag& f = *p.frags[i];
            bool failed = false;
            if (!try_decode(f, failed)) {
                if (failed)
                    ++c.malformed;
                continue;
            }
            out.fragment_received[i] = true;
            const auto& fc = f.content;
            if (fc.has_meta) {
                out.meta_received = true;
                out.meta = fc.meta;
                m.report = fc.report;
            }
            for (size_t k = 0; k < fc.q.size(); ++k) {
                const size_t v = f.h.first_vertex + k;
                const cv::Point3f pos(float(fc.q[k].c[0] * kQuantStepMm),
                                      float(fc.q[k].c[1] * kQuantStepMm),
                                      float(fc.q[k].c[2] * kQuantStepMm));
                m.pos_mm[v] = pos;
                m.state[v] = static_cast<core::VertexState>(fc.state[k]);
                t->last_pos[v] = pos;
                covered[v] = 1;
            }
        }
        out.vertices_lost_in_transit =
            size_t(std::count(covered.begin(), covered.end(), uint8_t(0)));
        if (!out.meta_received)
            m.update_report();  // the box's report went with fragment 0: describe what arrived
        const size_t frags_missing =
            size_t(std::count(out.fragment_received.begin(), out.fragment_received.end(), false));
        if (out.complete()) {
            ++c.frames_complete;
        } else {
            ++c.frames_partial;
            c.fragments_lost += frags_missing;
            c.vertices_lost += out.vertices_lost_in_transit;
        }
        frames.push_back(std::move(out));
    }

    // Closes every frame id below h: pending ones are emitted, never-seen ones counted lost.
    void advance(uint64_t h) {
        if (h <= closed_below)
            return;
        uint64_t seen = 0;
        for (auto it = closed.lower_bound(std::max(closed_below, lowest_seen));
             it != closed.end() && it->first < h; ++it)
            ++seen;
        while (!pending.empty() && pending.begin()->first < h) {
            auto node = pending.extract(pending.begin());
            emit(node.key(), node.mapped());
            ++seen;
        }
        const uint64_t from = std::max(closed_below, lowest_seen);
        c.frames_lost += h > from ? (h - from) - std::min(seen, h - from) : 0;
        closed_below = h;
    }

    void expire(int64_t now_ns) {
        uint64_t h = closed_below;
        for (const auto& [id, p] : pending)
            if (now_ns - p.first_rx >= config.partial_timeout_ns)
                h = std::max(h, id + 1);
        advance(h);
    }

    Status push(std::span<const uint8_t> d, int64_t rx) {
        ++c.datagrams;
        Header h;
        switch (detail::check_header(d, h)) {
            case detail::HeaderFault::none:
                break;
            case detail::HeaderFault::truncated:
                return reject(c.truncated, Errc::parse_error, "datagram: truncated");
            case detail::HeaderFault::bad_magic:
                return reject(c.bad_magic, Errc::parse_error, "datagram: not skincap (magic)");
            case detail::HeaderFault::bad_version:
                return reject(c.bad_version, Errc::not_supported,
                              "datagram: protocol version " + std::to_string(d[4]));
            case detail::HeaderFault::bad_checksum:
                return reject(c.bad_checksum, Errc::parse_error, "datagram: crc32c mismatch");
            case detail::HeaderFault::malformed:
                return reject(c.malformed, Errc::parse_error, "datagram: header fields invalid");
        }
        const uint32_t want = config.stream_id != 0 ? config.stream_id : stream;
        if (want != 0 && h.stream_id != want)
            return reject(c.foreign_stream, Errc::parse_error,
                          "datagram: stream " + std::to_string(h.stream_id) + " is not " +
                              std::to_string(want));
        if (h.type == PacketType::announce)
            return push_announce(h, d.subspan(kHeaderBytes));
        return push_fragment(h, d.subspan(kHeaderBytes), rx);
    }

    Status push_announce(const Header& h, std::span<const uint8_t> p) {
        if (p.size() < 13 || p.size() != 13u + p[12] || p[12] > 64)
            return reject(c.malformed, Errc::parse_error, "announce: length of box_name invalid");
        Announce a;
        a.stream_id = h.stream_id;
        a.protocol_version = h.version;
        a.topology_id = h.topology_id;
        a.last_frame_id = h.frame_id;
        a.transmit_ns = h.transmit_ns;
        a.keyframe_interval = detail::get_u16(p.data());
        a.max_payload_bytes = detail::get_u16(p.data() + 2);
        a.frame_rate_mhz = detail::get_u32(p.data() + 4);
        a.vertex_count = detail::get_u32(p.data() + 8);
        a.box_name.assign(p.begin() + 13, p.end());
        stream = h.stream_id;
        ++c.datagrams_ok;
        ++c.announces;
        last_announce = a;
        announces.push_back(std::move(a));
        while (announces.size() > 64)
            announces.pop_front();
        return {};
    }

    Status push_fragment(const Header& h, std::span<const uint8_t> p, int64_t rx) {
        const std::string where =
            "frame " + std::to_string(h.frame_id) + " fragment " + std::to_string(h.fragment_index);
        if (!started) {
            started = true;
            // The first frame seen may have overtaken a few older ones: leave them room.
            closed_below =
                h.frame_id - std::min<uint64_t>(h.frame_id, config.reorder_window_frames);
            highest = h.frame_id;
            lowest_seen = h.frame_id;
        }
        if (h.frame_id < closed_below || closed.count(h.frame_id)) {
            auto it = closed.find(h.frame_id);
            if (it != closed.end() && h.fragment_index < it->second.size() &&
                it->second[h.fragment_index])
                return reject(c.duplicates, Errc::parse_error, where + ": duplicate");
            return reject(c.late, Errc::parse_error, where + ": late, frame already flushed");
        }
        auto pit = pending.find(h.frame_id);
        if (pit != pending.end()) {
            const Header& f = pit->second.h;
            if (f.fragment_count != h.fragment_count || f.topology_id != h.topology_id ||
                f.capture_ns != h.capture_ns ||
                (f.flags & (flags::keyframe | flags::periodic)) !=
                    (h.flags & (flags::keyframe | flags::periodic)))
                return reject(c.malformed, Errc::parse_error,
                              where + ": disagrees with the frame's other fragments");
            if (pit->second.frags[h.fragment_index])
                return reject(c.duplicates, Errc::parse_error, where + ": duplicate");
        }
        if (((h.flags & flags::meta) != 0) != (h.fragment_index == 0))
            return reject(c.malformed, Errc::parse_error,
                          where + ": metadata flag must be set on fragment 0 only");

        if ((h.flags & flags::periodic) && !(h.flags & flags::keyframe))
            return reject(c.malformed, Errc::parse_error,
                          where + ": periodic flag on a fragment that is not a keyframe");

        Frag f;
        f.h = h;
        if (h.flags & flags::keyframe) {
            auto s = detail::decode_fragment(h, p, {}, f.content);
            if (!s.ok())
                return reject(c.malformed, s.error().code, s.error().message);
            if (const Topo* t = topo_for(h.topology_id); t && t->period != f.content.period)
                return reject(c.malformed, Errc::parse_error,
                              where + ": period (" + std::to_string(f.content.period.x) + ", " +
                                  std::to_string(f.content.period.y) +
                                  ") disagrees with topology " + std::to_string(h.topology_id) +
                                  "'s (" + std::to_string(t->period.x) + ", " +
                                  std::to_string(t->period.y) + ")");
            if (!learn_topology(h, f.content))
                return reject(c.malformed, Errc::parse_error,
                              where + ": grid coordinates contradict topology " +
                                  std::to_string(h.topology_id));
            f.decoded = true;
        } else {
            f.payload.assign(p.begin(), p.end());
            bool failed = false;
            if (!try_decode(f, failed) && failed)
                return reject(c.malformed, Errc::parse_error, where + ": bitstream invalid");
        }

        if (pit == pending.end()) {
            pit = pending.emplace(h.frame_id, Pending{}).first;
            pit->second.h = h;
            pit->second.frags.resize(h.fragment_count);
            pit->second.first_rx = rx;
            pit->second.min_tx = h.transmit_ns;
        }
        Pending& pf = pit->second;
        lowest_seen = std::min(lowest_seen, h.frame_id);
        pf.frags[h.fragment_index] = std::move(f);
        ++pf.received;
        pf.last_rx = rx;
        pf.min_tx = std::min(pf.min_tx, h.transmit_ns);
        if (stream == 0)
            stream = h.stream_id;
        ++c.datagrams_ok;

        if (pf.received == pf.frags.size()) {
            auto node = pending.extract(pit);
            emit(node.key(), node.mapped());
        }
        highest = std::max(highest, h.frame_id);
        if (highest + 1 > config.reorder_window_frames)
            advance(highest + 1 - config.reorder_window_frames);
        expire(rx);
        return {};
    }
};

Decoder::Decoder(const DecoderConfig& config) : impl_(std::make_unique<Impl>()) {
    impl_->config = config;
    impl_->stream = config.stream_id;
}
Decoder::~Decoder() = default;
Decoder::Decoder(Decoder&&) noexcept = default;
Decoder& Decoder::operator=(Decoder&&) noexcept = default;

Status Decoder::push(std::span<const uint8_t> datagram, int64_t receive_ns) {
    return impl_->push(datagram, receive_ns);
}

void Decoder::flush() {
    if (impl_->pending.empty())
        return;
    impl_->advance(impl_->pending.rbegin()->first + 1);
}

std::optional<DecodedFrame> Decoder::pop_frame() {
    if (impl_->frames.empty())
        return std::nullopt;
    DecodedFrame f = std::move(impl_->frames.front());
    impl_->frames.pop_front();
    return f;
}

std::optional<Announce> Decoder::pop_announce() {
    if (impl_->announces.empty())
        return std::nullopt;
    Announce a = std::move(impl_->announces.front());
    impl_->announces.pop_front();
    return a;
}

const std::optional<Announce>& Decoder::last_announce() const {
    return impl_->last_announce;
}
uint32_t Decoder::stream_id() const {
    return impl_->stream;
}
const DecoderCounters& Decoder::counters() const {
    return impl_->c;
}

}  // namespace skincap::net
