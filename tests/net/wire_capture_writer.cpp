// SPDX-License-Identifier: Apache-2.0
// Writes real encoded datagrams for the tools that read them:
//   wire_capture_writer pcap FILE EXPECTED  a pcap (Ethernet/IPv4/UDP to port 47800) of an
//       announce and 3 frames (keyframe first) of a simulated 800-vertex mesh, then a keyframe of
//       a sleeve closed on itself (60 vertices, 12 around: period_u 12), and, per datagram, the
//       fields the dissector test expects tshark to print (tab-separated)
//   wire_capture_writer corpus DIR          the same datagrams, one file each, and all of them as
//       one length-prefixed stream (the fuzz_wire seed corpus)
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "skincap/net/wire/wire.hpp"
#include "wire_sequence.hpp"

using namespace skincap;

namespace {

std::vector<std::vector<uint8_t>> datagrams(std::vector<std::string>& expected) {
    const uint32_t stream = 0x5EC0DE01;
    std::vector<std::vector<uint8_t>> out;
    net::Announce a;
    a.stream_id = stream;
    a.box_name = "skincap-box-1";
    a.frame_rate_mhz = 60000;
    a.vertex_count = 800;
    a.topology_id = 1;
    a.keyframe_interval = 60;
    a.max_payload_bytes = 1400;
    auto ad = net::encode_announce(a);
    if (!ad.ok() || !net::stamp_transmit(*ad, 1'000'000).ok())
        return {};
    out.push_back(*ad);
    expected.push_back("2\t0x5ec0de01\t0\t0\t1\t0\tskincap-box-1");
    auto seq = net::testing::make_sequence(core::Scenario::bulge, 3, 5);
    auto enc = net::Encoder::create({stream, 1400, 60});
    if (!enc.ok())
        return {};
    // After the open mesh, a periodic one (a new topology): 12 around (u wraps) by 5 along.
    std::vector<cv::Point2i> uv;
    for (int u = 0; u < 12; ++u)
        for (int v = 0; v < 5; ++v)
            uv.emplace_back(u, v);
    core::MeshFrame sleeve;
    sleeve.frame_index = seq.frames.size();
    sleeve.capture_ns = int64_t(sleeve.frame_index) * 16'666'667;
    sleeve.topology =
        std::make_shared<const core::MeshTopology>(core::MeshTopology::from_grid(uv, {12, 0}));
    for (const cv::Point2i& g : uv) {
        const double a = 2 * M_PI * g.x / 12;
        sleeve.pos_mm.emplace_back(float(40 * std::cos(a)), float(40 * std::sin(a)),
                                   float(300 + 5 * g.y));
        sleeve.state.push_back(core::VertexState::triangulated);
    }
    sleeve.update_report();
    seq.frames.push_back(std::move(sleeve));
    for (const auto& f : seq.frames) {
        net::FrameHealth m;
        m.processing_latency_ns = 4'200'000;
        m.late_triggers = 1;
        auto d = enc->encode(f, m);
        if (!d.ok())
            return {};
        for (auto& g : *d) {
            if (!net::stamp_transmit(g, f.capture_ns + 5'000'000).ok())
                return {};
            auto h = net::parse_header(g);
            expected.push_back("1\t0x5ec0de01\t" + std::to_string(h->frame_id) + "\t" +
                               std::to_string(h->fragment_index) + "\t" +
                               std::to_string(h->fragment_count) + "\t" +
                               std::to_string(h->vertex_count) + "\t");
            out.push_back(g);
        }
    }
    return out;
}

void le(std::string& s, uint64_t v, int n) {
    for (int i = 0; i < n; ++i)
        s.push_back(char(v >> (8 * i)));
}
void be(std::string& s, uint64_t v, int n) {
    for (int i = n - 1; i >= 0; --i)
        s.push_back(char(v >> (8 * i)));
}

uint16_t ip_checksum(const std::string& h) {
    uint32_t sum = 0;
    for (size_t i = 0; i + 1 < h.size(); i += 2)
        sum += uint32_t(uint8_t(h[i]) << 8 | uint8_t(h[i + 1]));
    while (sum >> 16)
        sum = (sum & 0xFFFF) + (sum >> 16);
    return uint16_t(~sum);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s pcap FILE EXPECTED | corpus DIR\n", argv[0]);
        return 2;
    }
    std::vector<std::string> expected;
    const auto dg = datagrams(expected);
    if (dg.empty()) {
        std::fprintf(stderr, "wire_capture_writer: encoding failed\n");
        return 1;
    }
    const std::string mode = argv[1];
    if (mode == "corpus") {
        for (size_t i = 0; i < dg.size(); ++i) {
            std::ofstream f(std::string(argv[2]) + "/datagram_" + std::to_string(i) + ".bin",
                            std::ios::binary);
            f.write(reinterpret_cast<const char*>(dg[i].data()), std::streamsize(dg[i].size()));
        }
        // All of them as one stream, each behind its 2-byte little-endian length (fuzz_wire).
        std::ofstream s(std::string(argv[2]) + "/stream.bin", std::ios::binary);
        for (const auto& d : dg) {
            const char len[2] = {char(d.size() & 0xFF), char(d.size() >> 8)};
            s.write(len, 2);
            s.write(reinterpret_cast<const char*>(d.data()), std::streamsize(d.size()));
        }
        return 0;
    }
    if (mode != "pcap" || argc < 4)
        return 2;
    std::string pcap;
    le(pcap, 0xA1B2C3D4, 4);  // classic pcap, microsecond stamps
    le(pcap, 2, 2);
    le(pcap, 4, 2);
    le(pcap, 0, 4);
    le(pcap, 0, 4);
    le(pcap, 65535, 4);
    le(pcap, 1, 4);  // LINKTYPE_ETHERNET
    for (size_t i = 0; i < dg.size(); ++i) {
        const auto& d = dg[i];
        std::string pkt;
        be(pkt, 0x02000000'0002ull, 6);  // dst MAC (locally administered)
        be(pkt, 0x02000000'0001ull, 6);  // src MAC
        be(pkt, 0x0800, 2);
        std::string ip;
        be(ip, 0x4500, 2);
        be(ip, 20 + 8 + d.size(), 2);
        be(ip, i + 1, 2);
        be(ip, 0x4000, 2);  // don't fragment
        be(ip, 0x4011, 2);  // TTL 64, UDP
        be(ip, 0, 2);
        be(ip, 0xC0A80A02, 4);  // 192.168.10.2 (the box)
        be(ip, 0xC0A80A01, 4);  // 192.168.10.1 (the workstation)
        const uint16_t sum = ip_checksum(ip);
        ip[10] = char(sum >> 8);
        ip[11] = char(sum);
        pkt += ip;
        be(pkt, 47800, 2);
        be(pkt, 47800, 2);
        be(pkt, 8 + d.size(), 2);
        be(pkt, 0, 2);  // no UDP checksum (allowed over IPv4)
        pkt.append(reinterpret_cast<const char*>(d.data()), d.size());
        le(pcap, 1700000000 + i / 60, 4);
        le(pcap, (i % 60) * 16667, 4);
        le(pcap, pkt.size(), 4);
        le(pcap, pkt.size(), 4);
        pcap += pkt;
    }
    std::ofstream(argv[2], std::ios::binary) << pcap;
    std::ofstream ex(argv[3]);
    for (const auto& e : expected)
        ex << e << "\n";
    return 0;
}
