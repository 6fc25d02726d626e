// SPDX-License-Identifier: Apache-2.0
// Encoder: mesh frames to self-contained datagrams (docs/wire-format.md, "Fragments").
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include "wire_internal.hpp"

namespace skincap::net {
namespace {

// The wire rebuilds faces from the grid and its period (core::MeshTopology::from_grid): a
// topology whose grid coordinates repeat (as corners: wrapped on a periodic axis), leave int16,
// whose period the wire cannot carry, or whose faces differ from that rule cannot be sent.
Status check_topology(const core::MeshTopology& t) {
    auto period_ok = [](int p) { return core::grid_period_ok(p, kMaxWirePeriod); };
    if (!period_ok(t.period.x) || !period_ok(t.period.y))
        return make_error(Errc::invalid_argument,
                          "frame topology: period (" + std::to_string(t.period.x) + ", " +
                              std::to_string(t.period.y) + ") not 0 or 3..32767");
    std::map<std::pair<int, int>, size_t> seen;
    for (size_t i = 0; i < t.grid_uv.size(); ++i) {
        const auto& g = t.grid_uv[i];
        if (g.x < INT16_MIN || g.x > INT16_MAX || g.y < INT16_MIN || g.y > INT16_MAX)
            return make_error(Errc::invalid_argument, "frame topology: grid_uv of vertex " +
                                                          std::to_string(i) + " outside int16");
        const cv::Point2i w = t.wrapped(g);
        if (!seen.emplace(std::pair{w.x, w.y}, i).second)
            return make_error(Errc::invalid_argument, "frame topology: grid_uv of vertex " +
                                                          std::to_string(i) +
                                                          " repeats another vertex's");
    }
    if (t.quads != core::MeshTopology::from_grid(t.grid_uv, t.period).quads)
        return make_error(Errc::invalid_argument,
                          "frame topology: quads are not those of MeshTopology::from_grid");
    return {};
}

// A change of period is a change of topology: the faces across the seam differ.
bool same_grid(const core::MeshTopology& a, const core::MeshTopology& b) {
    return a.grid_uv == b.grid_uv && a.period == b.period;
}

}  // namespace

Result<Encoder> Encoder::create(const EncoderConfig& config) {
    if (config.stream_id == 0)
        return make_error(Errc::invalid_argument, "encoder config: stream_id must be non-zero");
    if (config.max_payload_bytes < kMinMaxPayloadBytes ||
        config.max_payload_bytes > kMaxPayloadBytesLimit)
        return make_error(Errc::invalid_argument, "encoder config: max_payload_bytes " +
                                                      std::to_string(config.max_payload_bytes) +
                                                      " outside [" +
                                                      std::to_string(kMinMaxPayloadBytes) + ", " +
                                                      std::to_string(kMaxPayloadBytesLimit) + "]");
    if (config.keyframe_interval == 0)
        return make_error(Errc::invalid_argument, "encoder config: keyframe_interval must be >= 1");
    return Encoder(config);
}

Result<std::vector<std::vector<uint8_t>>> Encoder::encode(const core::MeshFrame& frame,
                                                          const FrameHealth& meta) {
    const std::string where = "frame " + std::to_string(frame.frame_index);
    if (!frame.topology)
        return make_error(Errc::invalid_argument, where + ": no topology");
    const core::MeshTopology& topo = *frame.topology;
    const size_t n = topo.vertex_count();
    if (frame.pos_mm.size() != n || frame.state.size() != n)
        return make_error(Errc::invalid_argument,
                          where + ": pos_mm/state sizes disagree with the topology");
    if (n > kMaxVertices)
        return make_error(Errc::invalid_argument,
                          where + ": more than " + std::to_string(kMaxVertices) + " vertices");

    // Quantise first: a bad position fails the frame before any state changes.
    std::vector<detail::QPos> q(n);
    for (size_t i = 0; i < n; ++i) {
        const cv::Point3f& p = frame.pos_mm[i];
        const float c[3] = {p.x, p.y, p.z};
        for (size_t k = 0; k < 3; ++k) {
            if (!std::isfinite(c[k]))
                return make_error(Errc::invalid_argument,
                                  where + ": vertex " + std::to_string(i) + " position not finite");
            const double s = std::nearbyint(double(c[k]) * (1 << kQuantShift));
            if (std::fabs(s) > detail::kQMax)
                return make_error(Errc::invalid_argument, where + ": vertex " + std::to_string(i) +
                                                              " position out of range");
            q[i].c[k] = int32_t(s);
        }
        if (static_cast<uint8_t>(frame.state[i]) > 3)
            return make_error(Errc::invalid_argument,
                              where + ": vertex " + std::to_string(i) + " state out of range");
    }

    bool key = force_key_ || frames_since_key_ + 1 >= config_.keyframe_interval || !topology_;
    if (topology_ != frame.topology && (!topology_ || !same_grid(*topology_, topo))) {
        if (auto s = check_topology(topo); !s.ok())
            return make_error(s.error().code, where + ": " + s.error().message);
        ++topology_id_;
        key = true;
    }
    topology_ = frame.topology;
    // Open topologies are coded exactly as before the period existed.
    const bool periodic = key && topo.period != cv::Point2i(0, 0);

    const size_t max = config_.max_payload_bytes;
    std::vector<std::vector<uint8_t>> out;
    size_t first = 0;
    do {
        std::vector<uint8_t> d(kHeaderBytes, 0);
        const bool with_meta = out.empty();
        if (with_meta) {
            d.resize(d.size() + kMetaBytes);
            detail::write_meta(d.data() + kHeaderBytes, frame.report, meta);
        }
        if (key) {
            d.resize(d.size() + 4);
            detail::put_u32(d.data() + d.size() - 4, uint32_t(n));
            if (periodic) {
                d.resize(d.size() + 4);
                detail::put_u16(d.data() + d.size() - 4, uint16_t(topo.period.x));
                detail::put_u16(d.data() + d.size() - 2, uint16_t(topo.period.y));
            }
        }
        detail::BitWriter w(d);
        detail::VertexCoder vc;
        vc.reset(std::min<size_t>(n - first, 2048));
        size_t i = first;
        for (; i < n && i - first < 0xFFFF; ++i) {
            const auto mark = w.mark();
            detail::encode_vertex(w, vc, key, topo.grid_uv[i], static_cast<uint8_t>(frame.state[i]),
                                  q[i]);
            if (w.bytes_if_flushed() > max) {
                w.rewind(mark);
                break;
            }
        }
        w.flush();
        if (i == first && n > 0)
            return make_error(Errc::internal, where + ": a vertex does not fit one datagram");
        Header h;
        h.flags = uint8_t((key ? flags::keyframe : 0) | (with_meta ? flags::meta : 0) |
                          (periodic ? flags::periodic : 0));
        h.stream_id = config_.stream_id;
        h.topology_id = topology_id_;
        h.frame_id = frame.frame_index;
        h.capture_ns = frame.capture_ns;
        h.fragment_index = uint16_t(out.size());
        h.first_vertex = uint32_t(first);
        h.vertex_count = uint16_t(i - first);
        h.payload_bytes = uint16_t(d.size() - kHeaderBytes);
        detail::write_header(d.data(), h);
        out.push_back(std::move(d));
        first = i;
        if (out.size() > 0xFFFF)
            return make_error(Errc::invalid_argument, where + ": more than 65535 fragments");
    } while (first < n);

    for (auto& d : out) {
        detail::put_u16(d.data() + 42, uint16_t(out.size()));
        detail::put_u32(d.data() + detail::kOffCrc, detail::datagram_crc(d));
    }
    frames_since_key_ = key ? 0 : frames_since_key_ + 1;
    force_key_ = false;
    last_frame_id_ = frame.frame_index;
    return out;
}

}  // namespace skincap::net
