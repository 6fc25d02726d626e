// SPDX-License-Identifier: Apache-2.0
// Stream recording (docs/stream-recording.md): writer with one write() per record, reader that
// resynchronises on the record magic and checks every record's CRC.
#include "skincap/net/wire/stream_recording.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace skincap::net {
namespace {

constexpr std::array<uint32_t, 256> make_crc_table() {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
        uint32_t c = i;
        for (int k = 0; k < 8; ++k)
            c = (c & 1u) != 0 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        t[i] = c;
    }
    return t;
}
constexpr std::array<uint32_t, 256> kCrcTable = make_crc_table();

void put_u16(uint8_t* p, uint16_t v) {
    p[0] = uint8_t(v);
    p[1] = uint8_t(v >> 8);
}
void put_u32(uint8_t* p, uint32_t v) {
    for (int i = 0; i < 4; ++i)
        p[i] = uint8_t(v >> (8 * i));
}
void put_u64(uint8_t* p, uint64_t v) {
    for (int i = 0; i < 8; ++i)
        p[i] = uint8_t(v >> (8 * i));
}
uint16_t get_u16(const uint8_t* p) {
    return uint16_t(p[0] | (p[1] << 8));
}
uint32_t get_u32(const uint8_t* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
uint64_t get_u64(const uint8_t* p) {
    return uint64_t(get_u32(p)) | uint64_t(get_u32(p + 4)) << 32;
}

std::array<uint8_t, kRecordingFileHeaderSize> file_header() {
    std::array<uint8_t, kRecordingFileHeaderSize> h{};
    std::memcpy(h.data(), kRecordingFileMagic, 8);
    put_u16(h.data() + 8, kRecordingVersion);
    put_u16(h.data() + 10, uint16_t(kRecordingFileHeaderSize));
    put_u32(h.data() + 12, 0);
    return h;
}

// Checks a file header; returns an empty string when it is valid, else what is wrong.
std::string check_file_header(const uint8_t* h, size_t n) {
    if (n < kRecordingFileHeaderSize || std::memcmp(h, kRecordingFileMagic, 8) != 0)
        return "not a skincap stream recording (file magic)";
    if (get_u16(h + 8) != kRecordingVersion)
        return "stream recording version " + std::to_string(get_u16(h + 8)) +
               " (this build reads version " + std::to_string(kRecordingVersion) + ")";
    if (get_u16(h + 10) != kRecordingFileHeaderSize)
        return "stream recording header size " + std::to_string(get_u16(h + 10));
    return {};
}

std::string errno_text() {
    return std::strerror(errno);
}

}  // namespace

uint32_t crc32_ieee(std::span<const uint8_t> bytes, uint32_t crc) {
    crc = ~crc;
    for (uint8_t b : bytes)
        crc = kCrcTable[(crc ^ b) & 0xFFu] ^ (crc >> 8);
    return ~crc;
}

std::vector<uint8_t> encode_record(int64_t receive_ns, std::span<const uint8_t> datagram) {
    std::vector<uint8_t> r(kRecordHeaderSize + datagram.size() + kRecordTrailerSize);
    put_u32(r.data(), kRecordMagic);
    put_u32(r.data() + 4, uint32_t(datagram.size()));
    put_u64(r.data() + 8, uint64_t(receive_ns));
    if (!datagram.empty())
        std::memcpy(r.data() + kRecordHeaderSize, datagram.data(), datagram.size());
    const size_t body = kRecordHeaderSize + datagram.size();
    put_u32(r.data() + body, crc32_ieee({r.data(), body}));
    return r;
}

// ---------------------------------------------------------------------------------------------
// Writer

Result<std::unique_ptr<StreamRecorder>> StreamRecorder::open(const std::filesystem::path& file) {
    // O_APPEND: every write() lands at the end, atomically positioned, even after a crash.
    const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (fd < 0)
        return make_error(Errc::io_error,
                          file.string() + ": cannot open for recording: " + errno_text());
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        const std::string why = errno_text();
        ::close(fd);
        return make_error(Errc::io_error, file.string() + ": " + why);
    }
    std::unique_ptr<StreamRecorder> rec(new StreamRecorder(fd, file));
    if (st.st_size == 0) {
        const auto h = file_header();
        if (::write(fd, h.data(), h.size()) != ssize_t(h.size()))
            return make_error(
                Errc::io_error,
                file.string() + ": cannot write the recording header: " + errno_text());
        rec->counters_.bytes += h.size();
    } else {
        std::array<uint8_t, kRecordingFileHeaderSize> h{};
        const ssize_t n = ::pread(fd, h.data(), h.size(), 0);
        const std::string bad = check_file_header(h.data(), n < 0 ? 0 : size_t(n));
        if (!bad.empty())
            return make_error(Errc::parse_error, file.string() + ": cannot append: " + bad);
    }
    return rec;
}

StreamRecorder::~StreamRecorder() {
    if (fd_ >= 0)
        ::close(fd_);
}

Status StreamRecorder::append(int64_t receive_ns, std::span<const uint8_t> datagram) {
    if (datagram.size() > kMaxRecordedDatagram) {
        ++counters_.write_failures;
        return make_error(Errc::invalid_argument, path_.string() + ": datagram of " +
                                                      std::to_string(datagram.size()) +
                                                      " bytes is larger than a record may hold");
    }
    buf_.resize(kRecordHeaderSize + datagram.size() + kRecordTrailerSize);
    put_u32(buf_.data(), kRecordMagic);
    put_u32(buf_.data() + 4, uint32_t(datagram.size()));
    put_u64(buf_.data() + 8, uint64_t(receive_ns));
    if (!datagram.empty())
        std::memcpy(buf_.data() + kRecordHeaderSize, datagram.data(), datagram.size());
    const size_t body = kRecordHeaderSize + datagram.size();
    put_u32(buf_.data() + body, crc32_ieee({buf_.data(), body}));
    // One write() per record: a kill lands between records or tears only this one. A short
    // write (disk full) leaves a torn record that the reader skips.
    size_t done = 0;
    while (done < buf_.size()) {
        const ssize_t n = ::write(fd_, buf_.data() + done, buf_.size() - done);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            ++counters_.write_failures;
            counters_.bytes += done;
            return make_error(Errc::io_error, path_.string() + ": recording write failed: " +
                                                  (n < 0 ? errno_text() : "no progress"));
        }
        done += size_t(n);
    }
    counters_.bytes += done;
    ++counters_.records;
    return {};
}

// ---------------------------------------------------------------------------------------------
// Reader

Result<std::unique_ptr<StreamRecordingReader>> StreamRecordingReader::open(
    const std::filesystem::path& file) {
    auto in = std::make_unique<std::ifstream>(file, std::ios::binary);
    if (!*in)
        return make_error(Errc::not_found, file.string() + ": cannot open the recording");
    return start(std::move(in), file.string());
}

Result<std::unique_ptr<StreamRecordingReader>> StreamRecordingReader::from_bytes(std::string bytes,
                                                                                 std::string name) {
    return start(std::make_unique<std::istringstream>(std::move(bytes), std::ios::binary),
                 std::move(name));
}

Result<std::unique_ptr<StreamRecordingReader>> StreamRecordingReader::start(
    std::unique_ptr<std::istream> in, std::string name) {
    std::unique_ptr<StreamRecordingReader> r(new StreamRecordingReader(std::move(in), name));
    const size_t n = r->fill(kRecordingFileHeaderSize);
    const std::string bad = check_file_header(r->buf_.data() + r->pos_, n);
    if (!bad.empty())
        return make_error(Errc::parse_error, name + ": " + bad);
    r->pos_ += kRecordingFileHeaderSize;
    return r;
}

size_t StreamRecordingReader::fill(size_t n) {
    if (buf_.size() - pos_ >= n || eof_)
        return buf_.size() - pos_;
    // Drop what was consumed, then read at least what is missing (in big chunks).
    buf_.erase(buf_.begin(), buf_.begin() + std::ptrdiff_t(pos_));
    pos_ = 0;
    constexpr size_t kChunk = 1 << 16;
    while (buf_.size() < n && !eof_) {
        const size_t old = buf_.size();
        buf_.resize(old + kChunk);
        in_->read(reinterpret_cast<char*>(buf_.data() + old), std::streamsize(kChunk));
        const auto got = size_t(in_->gcount());
        buf_.resize(old + got);
        if (got == 0 || !*in_)
            eof_ = true;
    }
    return buf_.size() - pos_;
}

bool StreamRecordingReader::next(RecordedDatagram& out) {
    for (;;) {
        const size_t avail = fill(kRecordHeaderSize);
        if (avail == 0)
            return false;
        const uint8_t* h = buf_.data() + pos_;
        const bool magic_ok = avail >= 4 && get_u32(h) == kRecordMagic;
        if (avail < kRecordHeaderSize && (magic_ok || avail < 4)) {
            // Too short for a header at the end: a record torn by a kill mid-write.
            counters_.torn_tail_bytes += avail;
            pos_ += avail;
            return false;
        }
        const uint32_t len = magic_ok ? get_u32(h + 4) : 0;
        if (!magic_ok || len > kMaxRecordedDatagram) {
            // Not at a record: pass one byte and look again (resynchronise on the magic).
            if (magic_ok)
                ++counters_.corrupt_records;
            ++counters_.skipped_bytes;
            ++pos_;
            continue;
        }
        const size_t total = kRecordHeaderSize + len + kRecordTrailerSize;
        const size_t have = fill(total);
        h = buf_.data() + pos_;
        if (have < total) {
            // The file ends inside this record. A torn tail, unless a later record starts in it
            // (a recorder appended after an earlier torn record): then only this one is bad.
            bool later = false;
            for (size_t i = 1; i + 4 <= have && !later; ++i)
                later = get_u32(h + i) == kRecordMagic;
            if (!later) {
                counters_.torn_tail_bytes += have;
                pos_ += have;
                return false;
            }
            ++counters_.corrupt_records;
            ++counters_.skipped_bytes;
            ++pos_;
            continue;
        }
        const size_t body = kRecordHeaderSize + len;
        if (crc32_ieee({h, body}) != get_u32(h + body)) {
            ++counters_.corrupt_records;
            ++counters_.skipped_bytes;
            ++pos_;
            continue;
        }
        out.receive_ns = int64_t(get_u64(h + 8));
        out.bytes.assign(h + kRecordHeaderSize, h + body);
        pos_ += total;
        ++counters_.records;
        return true;
    }
}

}  // namespace skincap::net
