// SPDX-License-Identifier: Apache-2.0
// Internals shared by the encoder and the decoder: byte order helpers, the bit stream, the
// predictor and the vertex coding of docs/wire-format.md ("Vertex bitstream"). Not installed.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/mesh.hpp"
#include "skincap/net/wire/wire.hpp"

namespace skincap::net::detail {

// --- little-endian fields ---
inline void put_u16(uint8_t* p, uint16_t v) {
    p[0] = uint8_t(v);
    p[1] = uint8_t(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
    for (int i = 0; i < 4; ++i)
        p[i] = uint8_t(v >> (8 * i));
}
inline void put_u64(uint8_t* p, uint64_t v) {
    for (int i = 0; i < 8; ++i)
        p[i] = uint8_t(v >> (8 * i));
}
inline uint16_t get_u16(const uint8_t* p) {
    return uint16_t(p[0] | (p[1] << 8));
}
inline uint32_t get_u32(const uint8_t* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
inline uint64_t get_u64(const uint8_t* p) {
    return uint64_t(get_u32(p)) | uint64_t(get_u32(p + 4)) << 32;
}
inline void put_f64(uint8_t* p, double v) {
    uint64_t u;
    std::memcpy(&u, &v, 8);
    put_u64(p, u);
}
inline double get_f64(const uint8_t* p) {
    const uint64_t u = get_u64(p);
    double v;
    std::memcpy(&v, &u, 8);
    return v;
}

// Header byte offsets (spec, "Header").
constexpr size_t kOffCrc = 52;

void write_header(uint8_t* dst, const Header& h);       // all fields, crc32c as given
Header read_header_fields(const uint8_t* src);          // no checks
uint32_t datagram_crc(std::span<const uint8_t> dgram);  // over header (crc field as 0) + payload

// Why parse_header failed; the decoder maps each to a counter.
enum class HeaderFault { none, truncated, bad_magic, bad_version, bad_checksum, malformed };
HeaderFault check_header(std::span<const uint8_t> dgram, Header& out);

// The metadata block of fragment 0 (kMetaBytes).
void write_meta(uint8_t* dst, const core::FrameReport& report, const FrameHealth& meta);
void read_meta(const uint8_t* src, core::FrameReport& report, FrameHealth& meta);

// --- bit stream, most significant bit first ---
class BitWriter {
  public:
    explicit BitWriter(std::vector<uint8_t>& out) : out_(out) {}
    void put(uint32_t value, int n) {  // n <= 32 low bits of value
        for (int i = n - 1; i >= 0; --i) {
            acc_ = uint8_t((acc_ << 1) | ((value >> i) & 1));
            if (++nbits_ == 8) {
                out_.push_back(acc_);
                acc_ = 0;
                nbits_ = 0;
            }
        }
    }
    void put_ones(int n) {
        while (n >= 32) {
            put(0xFFFFFFFFu, 32);
            n -= 32;
        }
        if (n > 0)
            put((1u << n) - 1, n);
    }
    size_t bytes_if_flushed() const { return out_.size() + (nbits_ > 0 ? 1 : 0); }
    void flush() {  // pads with zero bits to a byte boundary
        if (nbits_ > 0)
            put(0, 8 - nbits_);
    }
    struct Mark {
        size_t size;
        uint8_t acc;
        int nbits;
    };
    Mark mark() const { return {out_.size(), acc_, nbits_}; }
    void rewind(const Mark& m) {
        out_.resize(m.size);
        acc_ = m.acc;
        nbits_ = m.nbits;
    }

  private:
    std::vector<uint8_t>& out_;
    uint8_t acc_ = 0;
    int nbits_ = 0;
};

class BitReader {
  public:
    explicit BitReader(std::span<const uint8_t> in) : in_(in) {}
    uint32_t get(int n) {
        uint32_t v = 0;
        for (int i = 0; i < n; ++i)
            v = (v << 1) | bit();
        return v;
    }
    uint32_t bit() {
        if (pos_ >= in_.size() * 8) {
            overrun_ = true;
            return 0;
        }
        const uint32_t b = (in_[pos_ >> 3] >> (7 - (pos_ & 7))) & 1;
        ++pos_;
        return b;
    }
    bool overrun() const { return overrun_; }
    size_t bit_pos() const { return pos_; }
    size_t size_bits() const { return in_.size() * 8; }

  private:
    std::span<const uint8_t> in_;
    size_t pos_ = 0;
    bool overrun_ = false;
};

inline uint32_t zigzag(int64_t v) {
    return uint32_t((uint64_t(v) << 1) ^ uint64_t(v >> 63));
}
inline int64_t unzigzag(uint32_t z) {
    return int64_t(z >> 1) ^ -int64_t(z & 1);
}

// Exp-Golomb order 0 of values < 2^31.
void put_eg(BitWriter& w, uint32_t v);
bool get_eg(BitReader& r, uint32_t& v);

// Adaptive Rice code (LOCO-I style): k follows the running mean of the coded values.
struct RiceContext {
    uint64_t sum = 16;
    uint32_t n = 1;
    int k() const {
        int k = 0;
        while ((uint64_t(n) << k) < sum && k < 30)
            ++k;
        return k;
    }
    void update(uint32_t z) {
        sum += z;
        if (++n == 32) {  // halve: follow changes along the fragment
            sum = (sum + 1) >> 1;
            n = 16;
        }
    }
};
constexpr uint32_t kRiceEscape = 20;  // quotient at which the value is sent raw (32 bits)
void put_rice(BitWriter& w, RiceContext& c, uint32_t z);
bool get_rice(BitReader& r, RiceContext& c, uint32_t& z);

// Quantised position [steps of kQuantStepMm].
struct QPos {
    std::array<int32_t, 3> c{};
};
constexpr int32_t kQMax = (1 << 30) - 1;  // |coordinate| limit [steps]

// Spatial prediction from vertices already coded in the same fragment (spec, "Prediction").
enum PredClass { kParallelogram = 0, kLinear = 1, kCopy = 2, kPrevious = 3, kNone = 4 };
constexpr int kPredClasses = 4;

class FragmentPredictor {
  public:
    void reset(size_t expected);
    // Prediction for a vertex at grid (u, v), from the vertices added so far.
    PredClass predict(cv::Point2i uv, QPos& pred) const;
    void add(cv::Point2i uv, const QPos& q);

  private:
    int find(int u, int v) const;  // local index or -1
    std::vector<uint64_t> keys_;   // open addressing: (u,v) packed, 0 = empty
    std::vector<int32_t> idx_;
    std::vector<QPos> q_;
    size_t mask_ = 0;
};

// The per-fragment coder state: predictor, contexts, and the running grid/state predictions.
struct VertexCoder {
    FragmentPredictor pred;
    std::array<std::array<RiceContext, 3>, kPredClasses> rice{};
    size_t coded = 0;
    cv::Point2i prev_uv{0, 0};
    int row_v0 = 0;
    uint8_t prev_state = 0;
    void reset(size_t expected) {
        pred.reset(expected);
        rice = {};
        coded = 0;
        prev_uv = {0, 0};
        row_v0 = 0;
        prev_state = 0;
    }
};

void encode_vertex(BitWriter& w, VertexCoder& vc, bool with_grid, cv::Point2i uv, uint8_t state,
                   const QPos& q);
// uv: in (ordinary fragment: from the topology) or out (keyframe: from the stream).
bool decode_vertex(BitReader& r, VertexCoder& vc, bool with_grid, cv::Point2i& uv, uint8_t& state,
                   QPos& q);

// A fragment's payload decoded.
struct FragmentContent {
    bool has_meta = false;
    core::FrameReport report;
    FrameHealth meta;
    uint32_t total_vertices = 0;  // keyframes only
    cv::Point2i period{0, 0};     // keyframes with flags::periodic only
    std::vector<cv::Point2i> uv;  // keyframes: from the stream; ordinary: copied in
    std::vector<QPos> q;
    std::vector<uint8_t> state;
};

// Decodes a payload whose header checked out. For an ordinary fragment, uv_range holds the grid
// coordinates of its vertices (from the topology). The message names the failing field.
Status decode_fragment(const Header& h, std::span<const uint8_t> payload,
                       std::span<const cv::Point2i> uv_range, FragmentContent& out);

}  // namespace skincap::net::detail
