// SPDX-License-Identifier: Apache-2.0
// libFuzzer: stream recordings come from disk (a recorder killed mid-write, a copied or damaged
// file): the reader must reject a bad header with an error, skip torn and corrupt records with a
// count, never crash, and what it returns must round-trip through the writer's record encoding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "skincap/net/wire/stream_recording.hpp"

using namespace skincap::net;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    auto r = StreamRecordingReader::from_bytes(
        std::string(reinterpret_cast<const char*>(data), size), "fuzz.skcrec");
    if (!r.ok())
        return 0;
    std::string again(reinterpret_cast<const char*>(data), kRecordingFileHeaderSize);
    std::vector<RecordedDatagram> got;
    RecordedDatagram d;
    while ((*r)->next(d)) {
        if (d.bytes.size() > kMaxRecordedDatagram)
            __builtin_trap();
        const auto rec = encode_record(d.receive_ns, d.bytes);
        again.append(reinterpret_cast<const char*>(rec.data()), rec.size());
        got.push_back(d);
    }
    const auto& c = (*r)->counters();
    // Every input byte after the header is in a record, skipped, or in the torn tail.
    size_t in_records = 0;
    for (const auto& g : got)
        in_records += kRecordHeaderSize + g.bytes.size() + kRecordTrailerSize;
    if (in_records + c.skipped_bytes + c.torn_tail_bytes != size - kRecordingFileHeaderSize ||
        c.records != got.size())
        __builtin_trap();
    // What was accepted reads back identically and cleanly.
    auto r2 = StreamRecordingReader::from_bytes(again, "again.skcrec");
    if (!r2.ok())
        __builtin_trap();
    for (const auto& g : got) {
        if (!(*r2)->next(d) || d.receive_ns != g.receive_ns || d.bytes != g.bytes)
            __builtin_trap();
    }
    if ((*r2)->next(d) || (*r2)->counters().corrupt_records != 0 ||
        (*r2)->counters().skipped_bytes != 0 || (*r2)->counters().torn_tail_bytes != 0)
        __builtin_trap();
    return 0;
}
