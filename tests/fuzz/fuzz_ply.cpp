// SPDX-License-Identifier: Apache-2.0
// libFuzzer: PLY mesh frames come from outside (recorded streams, other tools): parse_ply must
// reject anything malformed with an error, never crash, and round-trip what it accepts.
#include <cstddef>
#include <cstdint>
#include <string>

#include "skincap/core/io/ply.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string bytes(reinterpret_cast<const char*>(data), size);
    auto r = skincap::core::parse_ply(bytes, "fuzz.ply");
    if (r.ok()) {
        // Whatever parses is internally consistent.
        const auto& f = *r;
        if (f.pos_mm.size() != f.topology->vertex_count() || f.state.size() != f.pos_mm.size())
            __builtin_trap();
        for (const auto& q : f.topology->quads)
            for (uint32_t i : q)
                if (i >= f.pos_mm.size())
                    __builtin_trap();
    }
    return 0;
}
