// SPDX-License-Identifier: Apache-2.0
// libFuzzer: datagrams come from the network. The decoder must count and drop anything malformed,
// never crash, and output only frames that are internally consistent. The input is pushed whole
// as one datagram, then split as a sequence of datagrams (2-byte little-endian length prefixes)
// into further decoders so that reassembly across datagrams is fuzzed too.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "skincap/net/wire/crc32c.hpp"
#include "skincap/net/wire/wire.hpp"

namespace {

void check(skincap::net::Decoder& dec) {
    while (auto f = dec.pop_frame()) {
        const auto& m = f->mesh;
        if (!m.topology || m.pos_mm.size() != m.topology->vertex_count() ||
            m.state.size() != m.pos_mm.size())
            __builtin_trap();
        for (auto s : m.state)
            if (static_cast<uint8_t>(s) > 3)
                __builtin_trap();
        for (const auto& q : m.topology->quads)
            for (uint32_t i : q)
                if (i >= m.pos_mm.size())
                    __builtin_trap();
        if (f->fragment_received.empty())
            __builtin_trap();
    }
    while (dec.pop_announce()) {
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::span<const uint8_t> in(data, size);
    (void)skincap::net::parse_header(in);
    skincap::net::Decoder one;
    (void)one.push(in, 0);
    one.flush();
    check(one);

    // Twice: as they are, and with each checksum made right, so that mutations get past the
    // CRC-32C into the fragment decoder and the reassembly.
    for (bool fix_crc : {false, true}) {
        skincap::net::Decoder many;
        int64_t rx = 0;
        size_t off = 0;
        while (off + 2 <= size) {
            const size_t len = size_t(data[off]) | size_t(data[off + 1]) << 8;
            off += 2;
            const size_t n = len < size - off ? len : size - off;
            std::vector<uint8_t> d(data + off, data + off + n);
            if (fix_crc && d.size() >= skincap::net::kHeaderBytes) {
                std::fill(d.begin() + 52, d.begin() + 56, uint8_t(0));
                const uint32_t crc = skincap::net::crc32c(d);
                for (int k = 0; k < 4; ++k)
                    d[52 + size_t(k)] = uint8_t(crc >> (8 * k));
            }
            (void)many.push(d, rx += 1'000'000);
            off += n;
            check(many);
        }
        many.flush();
        check(many);
    }
    return 0;
}
