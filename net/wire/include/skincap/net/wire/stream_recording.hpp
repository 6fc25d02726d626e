// SPDX-License-Identifier: Apache-2.0
// Stream recording: the raw datagrams of a stream, as they arrived, in an appendable file (spec:
// docs/stream-recording.md). Written by `skincap recv`, read back by `skincap recv --replay`.
// Each record goes to the file in one write(), so a recorder killed with SIGKILL loses at most the
// record in flight; the reader skips a torn tail record (and any corrupt record) and counts it.
// Pure file I/O (no sockets), so the reader builds into the fuzz tree.
#pragma once

#include <cstdint>
#include <filesystem>
#include <istream>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "skincap/core/base/result.hpp"

namespace skincap::net {

// File header: "SKCSTRM\0" then u16 version, u16 header size, u32 flags (0). Little-endian.
inline constexpr char kRecordingFileMagic[8] = {'S', 'K', 'C', 'S', 'T', 'R', 'M', '\0'};
inline constexpr uint16_t kRecordingVersion = 1;
inline constexpr size_t kRecordingFileHeaderSize = 16;
// Record: u32 magic, u32 datagram length, i64 receive_ns, datagram, u32 CRC-32.
inline constexpr uint32_t kRecordMagic = 0x31435253;  // "SRC1" in file byte order
inline constexpr size_t kRecordHeaderSize = 16;
inline constexpr size_t kRecordTrailerSize = 4;
inline constexpr size_t kMaxRecordedDatagram = 65535;  // the largest UDP payload, and more

// CRC-32 (IEEE 802.3, reflected, as zlib's crc32): covers a record's header and datagram.
uint32_t crc32_ieee(std::span<const uint8_t> bytes, uint32_t crc = 0);

// The bytes of one record (header, datagram, CRC), as written to the file.
std::vector<uint8_t> encode_record(int64_t receive_ns, std::span<const uint8_t> datagram);

struct RecorderCounters {
    uint64_t records = 0;
    uint64_t bytes = 0;           // file bytes written by this recorder, headers included
    uint64_t write_failures = 0;  // records not (fully) written: disk full, I/O error
};

// Appends records to a recording; creates it (with its file header) if absent or empty. An
// existing file must start with a valid header of this version. Not thread-safe.
class StreamRecorder {
  public:
    static Result<std::unique_ptr<StreamRecorder>> open(const std::filesystem::path& file);
    ~StreamRecorder();
    StreamRecorder(const StreamRecorder&) = delete;
    StreamRecorder& operator=(const StreamRecorder&) = delete;

    // One write() of the whole record. A failure is counted and returned, never thrown; the
    // caller decides whether to go on (a receiver goes on receiving).
    Status append(int64_t receive_ns, std::span<const uint8_t> datagram);

    const RecorderCounters& counters() const { return counters_; }
    const std::filesystem::path& path() const { return path_; }

  private:
    StreamRecorder(int fd, std::filesystem::path path) : fd_(fd), path_(std::move(path)) {}
    int fd_ = -1;
    std::filesystem::path path_;
    RecorderCounters counters_;
    std::vector<uint8_t> buf_;  // reused record buffer: no allocation per datagram
};

struct RecordedDatagram {
    int64_t receive_ns = 0;
    std::vector<uint8_t> bytes;
};

struct RecordingReadCounters {
    uint64_t records = 0;          // valid records returned
    uint64_t corrupt_records = 0;  // bad CRC or impossible length mid-file: skipped, resynced
    uint64_t skipped_bytes = 0;    // bytes passed over while resynchronising (not in a record)
    uint64_t torn_tail_bytes = 0;  // an incomplete last record (a recorder killed mid-write)
};

// Reads a recording record by record, from a file or from bytes in memory, with bounded memory.
class StreamRecordingReader {
  public:
    // Checks the file header; `name` (the file) appears in error messages.
    static Result<std::unique_ptr<StreamRecordingReader>> open(const std::filesystem::path& file);
    static Result<std::unique_ptr<StreamRecordingReader>> from_bytes(std::string bytes,
                                                                     std::string name);

    // The next valid record into `out`; false at the end of the recording. A corrupt record is
    // skipped (the reader searches for the next record magic) and counted, never returned.
    bool next(RecordedDatagram& out);

    const RecordingReadCounters& counters() const { return counters_; }
    const std::string& name() const { return name_; }

  private:
    StreamRecordingReader(std::unique_ptr<std::istream> in, std::string name)
        : in_(std::move(in)), name_(std::move(name)) {}
    static Result<std::unique_ptr<StreamRecordingReader>> start(std::unique_ptr<std::istream> in,
                                                                std::string name);
    // Makes at least n bytes available from pos_ if the input has them; returns what is available.
    size_t fill(size_t n);

    std::unique_ptr<std::istream> in_;
    std::string name_;
    std::vector<uint8_t> buf_;
    size_t pos_ = 0;
    bool eof_ = false;
    RecordingReadCounters counters_;
};

}  // namespace skincap::net
