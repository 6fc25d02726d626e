// SPDX-License-Identifier: Apache-2.0
// X-corner detection: ChESS ring response in int16 lanes, integer NMS, integer ring checks, and a
// point-symmetry sub-pixel fit on exact int64 sums (see the header for the method and guarantees).
#include "skincap/core/track/xcorner.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

namespace skincap::core {
namespace {

// The 16 ring offsets in increasing image angle, starting at +x. Radius 5: the FAST-16 derived
// ring of the ChESS paper. Radius 10: the 22.5-degree directions rounded (radii 9.85..10). Radius
// 3: the FAST-16 circle itself (radii 3..3.16). angle[]: atan2(dy, dx) in binary angle units,
// rounded; angle[16] closes the turn. Inner rings: the FAST radius-3 circle for radius 5, the
// radius-5 ring for radius 10; outer rings: the ring's directions at radius 7 (14), rounded. For
// radius 3 neither fits on whole pixels (radius 1.8 and 4.2 rounded are a few squares and
// diamonds), so its inner and outer rings are the ring's own directions at exactly 2 and 4.2 px,
// in 1/256 px (sub_bits 8) and bilinearly sampled like the rest; 5 and 10 keep whole pixels.
struct RingDef {
    int radius;
    int dx[16];
    int dy[16];
    int32_t angle[17];
    int idx[16];  // the inner ring (about 3/5 of the radius, same directions to ~4 degrees)
    int idy[16];
    int odx[16];  // the outer ring (about 7/5 of the radius)
    int ody[16];
    int extent;  // max |offset| over all three rings, whole pixels (rounded up)
    int32_t iangle[17];
    int32_t oangle[17];
    int sub_bits = 0;  // idx..ody in 1/2^sub_bits px
};
constexpr RingDef kRing5 = {5,
                            {5, 5, 3, 2, 0, -2, -3, -5, -5, -5, -3, -2, 0, 2, 3, 5},
                            {0, 2, 3, 5, 5, 5, 3, 2, 0, -2, -3, -5, -5, -5, -3, -2},
                            {0, 3969, 8192, 12415, 16384, 20353, 24576, 28799, 32768, 36737, 40960,
                             45183, 49152, 53121, 57344, 61567, 65536},
                            {3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1, 0, 1, 2, 3},
                            {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1},
                            {7, 7, 5, 3, 0, -3, -5, -7, -7, -7, -5, -3, 0, 3, 5, 7},
                            {0, 3, 5, 7, 7, 7, 5, 3, 0, -3, -5, -7, -7, -7, -5, -3},
                            7,
                            {0, 3356, 8192, 13028, 16384, 19740, 24576, 29412, 32768, 36124, 40960,
                             45796, 49152, 52508, 57344, 62180, 65536},
                            {0, 4223, 8192, 12161, 16384, 20607, 24576, 28545, 32768, 36991, 40960,
                             44929, 49152, 53375, 57344, 61313, 65536}};
constexpr RingDef kRing10 = {10,
                             {10, 9, 7, 4, 0, -4, -7, -9, -10, -9, -7, -4, 0, 4, 7, 9},
                             {0, 4, 7, 9, 10, 9, 7, 4, 0, -4, -7, -9, -10, -9, -7, -4},
                             {0, 4362, 8192, 12022, 16384, 20746, 24576, 28406, 32768, 37130, 40960,
                              44790, 49152, 53514, 57344, 61174, 65536},
                             {5, 5, 3, 2, 0, -2, -3, -5, -5, -5, -3, -2, 0, 2, 3, 5},
                             {0, 2, 3, 5, 5, 5, 3, 2, 0, -2, -3, -5, -5, -5, -3, -2},
                             {14, 13, 10, 6, 0, -6, -10, -13, -14, -13, -10, -6, 0, 6, 10, 13},
                             {0, 6, 10, 13, 14, 13, 10, 6, 0, -6, -10, -13, -14, -13, -10, -6},
                             14,
                             {0, 3969, 8192, 12415, 16384, 20353, 24576, 28799, 32768, 36737, 40960,
                              45183, 49152, 53121, 57344, 61567, 65536},
                             {0, 4510, 8192, 11874, 16384, 20894, 24576, 28258, 32768, 37278, 40960,
                              44642, 49152, 53662, 57344, 61026, 65536}};

// Radius 3's inner and outer rings: r_q8 / 256 px along the FAST circle's directions, whose unit
// vectors are (1, 0), (3, 1) / sqrt(10), (1, 1) / sqrt(2) and their mirror images; components in
// 1/65536 (0.316228, 0.707107, 0.948683 rounded), products rounded half away from zero.
constexpr int kUnit3Q16[4][2] = {{65536, 0}, {62172, 20724}, {46341, 46341}, {20724, 62172}};
constexpr int scale_q16(int r_q8, int u_q16) {
    const int m = (r_q8 * (u_q16 < 0 ? -u_q16 : u_q16) + 32768) >> 16;
    return u_q16 < 0 ? -m : m;
}
constexpr int ring3_component(int r_q8, int n, bool y) {
    // n in 0..15: quadrant q = n / 4 rotates the first quadrant's vector by q quarter turns.
    const int ux = kUnit3Q16[n & 3][0];
    const int uy = kUnit3Q16[n & 3][1];
    const int q = n >> 2;
    const int rx = q == 0 ? ux : q == 1 ? -uy : q == 2 ? -ux : uy;
    const int ry = q == 0 ? uy : q == 1 ? ux : q == 2 ? -uy : -ux;
    return scale_q16(r_q8, y ? ry : rx);
}
constexpr int kRing3InnerQ8 = 512;   // 2 px
constexpr int kRing3OuterQ8 = 1075;  // 4.2 px (4.199)
constexpr RingDef make_ring3() {
    RingDef d = {3,
                 {3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1, 0, 1, 2, 3},
                 {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1},
                 {0, 3356, 8192, 13028, 16384, 19740, 24576, 29412, 32768, 36124, 40960, 45796,
                  49152, 52508, 57344, 62180, 65536},
                 {},
                 {},
                 {},
                 {},
                 5,
                 {},
                 {},
                 8};
    for (int n = 0; n < 16; ++n) {
        d.idx[n] = ring3_component(kRing3InnerQ8, n, false);
        d.idy[n] = ring3_component(kRing3InnerQ8, n, true);
        d.odx[n] = ring3_component(kRing3OuterQ8, n, false);
        d.ody[n] = ring3_component(kRing3OuterQ8, n, true);
    }
    for (int n = 0; n <= 16; ++n) {
        d.iangle[n] = d.angle[n];
        d.oangle[n] = d.angle[n];
    }
    return d;
}
constexpr RingDef kRing3 = make_ring3();
static_assert(kRing3.odx[0] == kRing3OuterQ8 && kRing3.ody[4] == kRing3OuterQ8 &&
              kRing3.idx[8] == -kRing3InnerQ8 && kRing3.idy[12] == -kRing3InnerQ8);
static_assert(kRing3.extent * 256 >= kRing3OuterQ8);

const RingDef& ring_def(int radius) {
    return radius == 10 ? kRing10 : radius == 3 ? kRing3 : kRing5;
}

struct Ring {
    const RingDef* def;
    ptrdiff_t step;
    ptrdiff_t off[16];
    // The inner and outer rings in 1/256 px (whole pixels x 256 for radius 5 and 10).
    int32_t inner_x[16], inner_y[16];
    int32_t outer_x[16], outer_y[16];
    // Whole-pixel inner and outer rings (def->sub_bits 0: radius 5 and 10) as pointer offsets too:
    // sampled with the ring's own bilinear weights, the same values without a pointer per sample.
    ptrdiff_t inner_off[16], outer_off[16];
};

Ring make_ring(int radius, ptrdiff_t step) {
    Ring r{&ring_def(radius), step, {}, {}, {}, {}, {}, {}, {}};
    const int up = kXCornerPosBits - r.def->sub_bits;
    for (int n = 0; n < 16; ++n) {
        r.off[n] = r.def->dy[n] * step + r.def->dx[n];
        if (r.def->sub_bits == 0) {
            r.inner_off[n] = r.def->idy[n] * step + r.def->idx[n];
            r.outer_off[n] = r.def->ody[n] * step + r.def->odx[n];
        }
        r.inner_x[n] = r.def->idx[n] * (1 << up);
        r.inner_y[n] = r.def->idy[n] * (1 << up);
        r.outer_x[n] = r.def->odx[n] * (1 << up);
        r.outer_y[n] = r.def->ody[n] * (1 << up);
    }
    return r;
}

// ---------------------------------------------------------------------------------------------
// Response. Every intermediate fits int16: |a_n - a_{n+4}| <= 510, SR, DR <= 2040,
// |5 ring - 16 cross| <= 20400, response in [-30600, 10200]. Written as fixed-width lane loops
// (struct of arrays, constant trip count) so that g++ -O2 turns them into 8- or 16-lane integer
// vector code on SSE2 and NEON alike; integer results do not depend on how they are vectorised.
constexpr int kLanes = 16;

template <int N>
inline void response_lanes(const uint8_t* c, const Ring& ring, int16_t* out) {
    int16_t a[8][N];
    int16_t dr[N];
    for (int k = 0; k < N; ++k)
        dr[k] = 0;
    for (int n = 0; n < 8; ++n) {
        const uint8_t* p = c + ring.off[n];
        const uint8_t* q = c + ring.off[n + 8];
        for (int k = 0; k < N; ++k) {
            const int16_t x = p[k];
            const int16_t y = q[k];
            a[n][k] = static_cast<int16_t>(x + y);
            const int16_t d = static_cast<int16_t>(x - y);
            dr[k] = static_cast<int16_t>(dr[k] + (d < 0 ? -d : d));
        }
    }
    int16_t sr[N];
    for (int k = 0; k < N; ++k)
        sr[k] = 0;
    for (int n = 0; n < 4; ++n) {
        for (int k = 0; k < N; ++k) {
            const int16_t d = static_cast<int16_t>(a[n][k] - a[n + 4][k]);
            sr[k] = static_cast<int16_t>(sr[k] + (d < 0 ? -d : d));
        }
    }
    const uint8_t* up = c - ring.step;
    const uint8_t* down = c + ring.step;
    int16_t cross[N];
    for (int k = 0; k < N; ++k)
        cross[k] = static_cast<int16_t>(c[k] + c[k - 1] + c[k + 1] + up[k] + down[k]);
    int16_t res[N];  // local: no aliasing between the image and out to check at run time
    for (int k = 0; k < N; ++k) {
        const int16_t ring_sum = static_cast<int16_t>(a[0][k] + a[1][k] + a[2][k] + a[3][k] +
                                                      a[4][k] + a[5][k] + a[6][k] + a[7][k]);
        const int16_t m = static_cast<int16_t>(5 * ring_sum - 16 * cross[k]);
        res[k] = static_cast<int16_t>(5 * (sr[k] - dr[k]) - (m < 0 ? -m : m));
    }
    std::copy(res, res + N, out);
}

inline int32_t response_at(const uint8_t* c, const Ring& ring) {
    int a[8];
    int dr = 0;
    for (int n = 0; n < 8; ++n) {
        const int x = c[ring.off[n]];
        const int y = c[ring.off[n + 8]];
        a[n] = x + y;
        dr += std::abs(x - y);
    }
    int sr = 0;
    int ring_sum = 0;
    for (int n = 0; n < 4; ++n)
        sr += std::abs(a[n] - a[n + 4]);
    for (int n = 0; n < 8; ++n)
        ring_sum += a[n];
    const int cross = c[0] + c[-1] + c[1] + c[-ring.step] + c[ring.step];
    return 5 * (sr - dr) - std::abs(5 * ring_sum - 16 * cross);
}

// Largest of 16 responses (a vectorised integer reduction: the order does not matter).
inline int16_t block_max(const int16_t* r) {
    int16_t m = std::numeric_limits<int16_t>::min();
    for (int k = 0; k < kLanes; ++k)
        m = std::max(m, r[k]);
    return m;
}

// Responses of row pointer `row` for x in [x0, x1) into out[x0..x1).
void response_row(const uint8_t* row, const Ring& ring, int x0, int x1, int16_t* out) {
    if (x1 - x0 < kLanes) {
        for (int x = x0; x < x1; ++x)
            out[x] = static_cast<int16_t>(response_at(row + x, ring));
        return;
    }
    for (int x = x0;; x += kLanes) {
        // The last block overlaps the previous one instead of a scalar tail: same values.
        const int xs = std::min(x, x1 - kLanes);
        response_lanes<kLanes>(row + xs, ring, out + xs);
        if (xs == x1 - kLanes)
            break;
    }
}

// ---------------------------------------------------------------------------------------------
// Ring checks around the refined point.
struct RingInfo {
    int32_t contrast = 0;
    uint16_t axis[2] = {0, 0};
    uint16_t bright = 0;
    int8_t polarity = 0;
};

inline int32_t wrap_half(int32_t a) {  // to [-32768, 32768)
    return static_cast<int32_t>(static_cast<int16_t>(static_cast<uint16_t>(a & 0xffff)));
}

// Bilinear sample at c + off, weights fx, fy in 1/256, result in 1/256 grey levels (<= 65280).
inline int32_t bilinear(const uint8_t* c, ptrdiff_t off, ptrdiff_t step, int32_t fx, int32_t fy) {
    const uint8_t* q = c + off;
    const int32_t top = (256 - fx) * q[0] + fx * q[1];
    const int32_t bottom = (256 - fx) * q[step] + fx * q[step + 1];
    return ((256 - fy) * top + fy * bottom + 128) >> 8;
}

// The same at the point (x_q8, y_q8) / 256 (non-negative): for whole-pixel offsets from a point,
// exactly bilinear() with that point's weights.
inline int32_t bilinear_at(const cv::Mat& img, int32_t x_q8, int32_t y_q8) {
    const uint8_t* c = img.ptr<uint8_t>(y_q8 >> kXCornerPosBits) + (x_q8 >> kXCornerPosBits);
    return bilinear(c, 0, static_cast<ptrdiff_t>(img.step[0]), x_q8 & (kXCornerPosScale - 1),
                    y_q8 & (kXCornerPosScale - 1));
}

// Sign changes of v (deviations from the ring mean, > 0 bright) around the ring and their angles
// by linear interpolation between the two samples. Returns the count (5: more than four).
int ring_crossings(const int32_t* v, const int32_t* ang, int cross_at[4], int32_t t[5]) {
    int ncross = 0;
    for (int n = 0; n < 16; ++n) {
        if ((v[n] > 0) != (v[(n + 1) & 15] > 0)) {
            if (ncross == 4)
                return 5;
            cross_at[ncross++] = n;
        }
    }
    for (int k = 0; k < ncross; ++k) {
        const int n = cross_at[k];
        const int64_t va = v[n];
        const int64_t vb = v[(n + 1) & 15];
        t[k] = ang[n] + static_cast<int32_t>((ang[n + 1] - ang[n]) * va / (va - vb));
    }
    if (ncross == 4)
        t[4] = t[0] + kBinaryAngleTurn;
    return ncross;
}

// Largest angle between a crossing of ring a and the nearest crossing of ring b going the same
// way (dark to bright or back). Both have four crossings; a_up / b_up: crossing 0 goes up.
int32_t max_bend(const int32_t* ta, bool a_up, const int32_t* tb, bool b_up) {
    int32_t worst = 0;
    for (int k = 0; k < 4; ++k) {
        int32_t best = kBinaryAngleTurn;
        for (int j = (a_up == b_up ? k : k + 1) & 1; j < 4; j += 2)
            best = std::min(best, std::abs(wrap_half(tb[j] - ta[k])));
        worst = std::max(worst, best);
    }
    return worst;
}

// The three rings, sampled bilinearly around the refined point (x_q8, y_q8).
XCornerReject check_ring(const cv::Mat& img, int32_t x_q8, int32_t y_q8, const Ring& ring,
                         const XCornerParams& p, RingInfo& info) {
    const int32_t fx = x_q8 & (kXCornerPosScale - 1);
    const int32_t fy = y_q8 & (kXCornerPosScale - 1);
    const uint8_t* c = img.ptr<uint8_t>(y_q8 >> kXCornerPosBits) + (x_q8 >> kXCornerPosBits);
    const ptrdiff_t step = ring.step;
    int32_t v[16], vin[16], vout[16];
    int32_t sum = 0, sum_in = 0, sum_out = 0;
    const bool whole_px = ring.def->sub_bits == 0;
    for (int n = 0; n < 16; ++n) {
        v[n] = bilinear(c, ring.off[n], step, fx, fy);
        if (whole_px) {
            vin[n] = bilinear(c, ring.inner_off[n], step, fx, fy);
            vout[n] = bilinear(c, ring.outer_off[n], step, fx, fy);
        } else {
            vin[n] = bilinear_at(img, x_q8 + ring.inner_x[n], y_q8 + ring.inner_y[n]);
            vout[n] = bilinear_at(img, x_q8 + ring.outer_x[n], y_q8 + ring.outer_y[n]);
        }
        sum += v[n];
        sum_in += vin[n];
        sum_out += vout[n];
    }
    int64_t proj_in = 0;   // projections of the inner and outer rings on the ring, all about their
    int64_t proj_out = 0;  // own means
    int64_t norm = 0;
    for (int n = 0; n < 16; ++n) {
        v[n] = 16 * v[n] - sum;  // 16 x 256 x (sample - ring mean); > 0 is bright
        vin[n] = 16 * vin[n] - sum_in;
        vout[n] = 16 * vout[n] - sum_out;
        proj_in += static_cast<int64_t>(vin[n]) * v[n];
        proj_out += static_cast<int64_t>(vout[n]) * v[n];
        norm += static_cast<int64_t>(v[n]) * v[n];
    }
    const int32_t* ang = ring.def->angle;
    int cross_at[4];
    int32_t t[5];
    if (ring_crossings(v, ang, cross_at, t) != 4)
        return XCornerReject::sectors;

    // Sector k runs from the sample after crossing k to the sample of crossing k + 1.
    int64_t mean[4];
    for (int k = 0; k < 4; ++k) {
        const int first = cross_at[k] + 1;
        const int last = k == 3 ? cross_at[0] + 16 : cross_at[k + 1];
        int64_t s = 0;
        for (int n = first; n <= last; ++n)
            s += v[n & 15];
        mean[k] = s / (last - first + 1);
    }
    const bool up0 = v[(cross_at[0] + 1) & 15] > 0;  // sectors 0, 2 bright, or 1, 3
    const int b0 = up0 ? 0 : 1;
    const int64_t lo_bright = std::min(mean[b0], mean[b0 + 2]);
    const int64_t hi_bright = std::max(mean[b0], mean[b0 + 2]);
    const int64_t lo_dark = std::min(mean[1 - b0], mean[3 - b0]);
    const int64_t hi_dark = std::max(mean[1 - b0], mean[3 - b0]);
    const int64_t cmin = lo_bright - hi_dark;
    const int64_t cmax = hi_bright - lo_dark;
    if (cmin < 16 * 256 * static_cast<int64_t>(p.min_sector_contrast))
        return XCornerReject::sectors;
    if (cmin * 1000 < p.min_sector_balance_permille * cmax)
        return XCornerReject::sectors;
    // Radial consistency: an X-corner is constant along rays from its centre, so the inner and
    // outer rings repeat the ring (ratios ~1; blur lowers the inner one, raises the outer). A
    // smooth saddle of the intensity (between blobs) scales with r^2 (inner 0.36, outer 2), a cone
    // with r; the saddle-like gaps between letters or strokes do not reach the outer ring.
    if (proj_in * 1000 < p.min_inner_radial_permille * norm ||
        proj_out * 1000 < p.min_outer_radial_permille * norm ||
        proj_out * 1000 > p.max_outer_radial_permille * norm)
        return XCornerReject::sectors;

    // Straight boundaries through the centre: each ring's crossings opposite each other, and the
    // inner and outer rings' crossings in the same directions (curved strokes, touching letters
    // and junctions off the centre bend).
    const int32_t e0 = wrap_half(t[2] - t[0] - kBinaryAngleTurn / 2);
    const int32_t e1 = wrap_half(t[3] - t[1] - kBinaryAngleTurn / 2);
    if (std::abs(e0) > p.max_opposite_error || std::abs(e1) > p.max_opposite_error)
        return XCornerReject::sectors;
    int cin[4], cout[4];
    int32_t tin[5], tout[5];
    if (ring_crossings(vin, ring.def->iangle, cin, tin) != 4 ||
        ring_crossings(vout, ring.def->oangle, cout, tout) != 4)
        return XCornerReject::sectors;
    const bool up_in = vin[(cin[0] + 1) & 15] > 0;
    const bool up_out = vout[(cout[0] + 1) & 15] > 0;
    if (max_bend(t, up0, tin, up_in) > p.max_inner_bend ||
        max_bend(t, up0, tout, up_out) > p.max_outer_bend ||
        max_bend(tin, up_in, tout, up_out) > p.max_inner_outer_bend)
        return XCornerReject::sectors;

    const int32_t la = (t[0] + e0 / 2) & 32767;
    const int32_t lb = (t[1] + e1 / 2) & 32767;
    info.axis[0] = static_cast<uint16_t>(std::min(la, lb));
    info.axis[1] = static_cast<uint16_t>(std::max(la, lb));
    const int32_t m0 = t[b0] + (t[b0 + 1] - t[b0]) / 2;
    const int32_t m2 = t[b0 + 2] + (t[b0 + 3] - t[b0 + 2]) / 2;
    info.bright =
        static_cast<uint16_t>((m0 + wrap_half(m2 - m0 - kBinaryAngleTurn / 2) / 2) & 32767);
    info.polarity = info.bright < 16384 ? 1 : -1;
    info.contrast = static_cast<int32_t>(cmin / (16 * 256));
    return XCornerReject::none;
}

// ---------------------------------------------------------------------------------------------
// Sub-pixel refinement by point symmetry.
constexpr int kMaxRefineRadius = 6;
constexpr int kMaxRefineRadiusRing3 = 3;  // ring radius 3: the window no wider than the ring
constexpr int kMaxDrift_px = 3;  // the refined point may lie up to 3 px from the response peak
constexpr int kMaxPairs = 64;    // pairs per parity class; radius 6 has at most 56

// Border a candidate needs: the rings (+1 for bilinear sampling) and the smoothed patch (radius
// refine + 5, see Local) around a point up to kMaxDrift_px away.
int refine_margin(const XCornerParams& p) {
    return std::max(ring_def(p.ring_radius_px).extent + 1, p.refine_radius_px + 5) + kMaxDrift_px;
}

// The smoothed patch J (5x5 binomial, x256, <= 65280) and its 5-point derivatives (x12) around
// a pixel, all three indexed alike: idx(x, y) = (y + kPC) * kPW + (x + kPC). The symmetry centre
// c stays within +-1.5 px of the patch centre (the refinement re-centres the patch when it leaves
// +-1 px; the secant step adds 1/2), so the pairs use gradients within gr = window + 1 of it,
// J within gr + 2, pixels within gr + 4. The passes run over fixed widths (zeros and garbage in
// the lanes outside the patch, never read) so that they vectorise: 16-lane rows for windows up
// to radius 4, 24-lane rows up to 6.
template <int MaxRadius>
struct Layout {
    static constexpr int kPC = MaxRadius + 3;              // patch centre index
    static constexpr int kPW = (2 * kPC + 1 + 7) / 8 * 8;  // row stride, lanes of 8
    static constexpr int kPRows = 2 * kPC + 1;             // J / gradient rows
    static constexpr int kRawC = kPC + 2;                  // raw patch centre index
    static constexpr int kRawW = kPW + 8;                  // >= kPW + 4 (binomial)
    static constexpr int kRawRows = 2 * kRawC + 1;
    static constexpr int kGC0 = kPC - (MaxRadius + 1);                 // first gradient column
    static constexpr int kGW = (2 * (MaxRadius + 1) + 1 + 3) / 4 * 4;  // lanes of 4
    static_assert(kGC0 >= 2 && kGC0 + kGW + 2 <= kPW);
    static constexpr int idx(int x, int y) { return (y + kPC) * kPW + (x + kPC); }
};
using SmallLayout = Layout<4>;                 // refine radius 2..4: 16-lane rows
using LargeLayout = Layout<kMaxRefineRadius>;  // 5..6: 24-lane rows

template <class Lay>
struct Local {
    uint16_t j[Lay::kPRows * Lay::kPW];
    int32_t gx[Lay::kPRows * Lay::kPW];
    int32_t gy[Lay::kPRows * Lay::kPW];
};

// c: the patch centre in an image row; room: pixels of that row left of c, right of c.
template <class Lay>
void build_local(const uint8_t* c, ptrdiff_t step, int room_left, int room_right, int radius,
                 Local<Lay>& L) {
    constexpr int kPW = Lay::kPW;
    constexpr int kRawW = Lay::kRawW;
    const int gr = radius + 1;
    const int jr = gr + 2;
    const int rr = jr + 2;
    uint8_t raw[Lay::kRawRows * kRawW];
    if (room_left >= Lay::kRawC && room_right >= kRawW - Lay::kRawC) {
        // Whole fixed-width rows (a constant-size copy; the pixels past the patch are unused).
        for (int y = -rr; y <= rr; ++y)
            std::memcpy(raw + (y + Lay::kRawC) * kRawW, c + y * step - Lay::kRawC, kRawW);
    } else {
        std::fill(raw, raw + Lay::kRawRows * kRawW, uint8_t{0});
        for (int y = -rr; y <= rr; ++y)
            std::copy(c + y * step - rr, c + y * step + rr + 1,
                      raw + (y + Lay::kRawC) * kRawW + Lay::kRawC - rr);
    }
    // Horizontal pass: h column k is J column k (x = k - kPC), from raw columns k .. k + 4.
    uint16_t h[Lay::kRawRows * kPW];
    for (int r = Lay::kRawC - rr; r <= Lay::kRawC + rr; ++r) {
        const uint8_t* q = raw + r * kRawW;
        uint16_t* o = h + r * kPW;
        for (int k = 0; k < kPW; ++k)
            o[k] =
                static_cast<uint16_t>(q[k] + 4 * q[k + 1] + 6 * q[k + 2] + 4 * q[k + 3] + q[k + 4]);
    }
    // Vertical pass: J row r (y = r - kPC) from h rows r .. r + 4.
    for (int r = Lay::kPC - jr; r <= Lay::kPC + jr; ++r) {
        const uint16_t* q = h + r * kPW;
        uint16_t* o = L.j + r * kPW;
        for (int k = 0; k < kPW; ++k)
            o[k] = static_cast<uint16_t>(q[k] + 4 * q[k + kPW] + 6 * q[k + 2 * kPW] +
                                         4 * q[k + 3 * kPW] + q[k + 4 * kPW]);
    }
    for (int r = Lay::kPC - gr; r <= Lay::kPC + gr; ++r) {
        const uint16_t* q = L.j + r * kPW + Lay::kGC0;
        int32_t* ox = L.gx + r * kPW + Lay::kGC0;
        int32_t* oy = L.gy + r * kPW + Lay::kGC0;
        for (int k = 0; k < Lay::kGW; ++k) {
            ox[k] = q[k - 2] - 8 * q[k - 1] + 8 * q[k + 1] - q[k + 2];
            oy[k] = q[k - 2 * kPW] - 8 * q[k - kPW] + 8 * q[k + kPW] - q[k + 2 * kPW];
        }
    }
}

// The pairs (u, v = 2c - u) of the window, per parity class of the centre in half pixels
// c2 = 2 cb + par: u = cb + (e + par) / 2, v = cb + (par - e) / 2 with e = u - v (half pixels),
// |e| <= 2 radius, each pair once (e = 0, u = v = c, carries nothing). Stored as index offsets
// from idx(cb).
struct PairTable {
    int16_t ou[4][kMaxPairs];
    int16_t ov[4][kMaxPairs];
    int n[4];
};

void make_pair_table(int radius, int stride, PairTable& t) {
    for (int cls = 0; cls < 4; ++cls) {
        const int px = cls & 1;
        const int py = cls >> 1;
        int n = 0;
        for (int ey = -2 * radius; ey <= 2 * radius; ++ey) {
            for (int ex = -2 * radius; ex <= 2 * radius; ++ex) {
                if (((ex - px) & 1) != 0 || ((ey - py) & 1) != 0)
                    continue;
                if (ex * ex + ey * ey > 4 * radius * radius)
                    continue;
                if (ey < 0 || (ey == 0 && ex <= 0))
                    continue;
                t.ou[cls][n] = static_cast<int16_t>(((ey + py) / 2) * stride + (ex + px) / 2);
                t.ov[cls][n] = static_cast<int16_t>(((py - ey) / 2) * stride + (px - ex) / 2);
                ++n;
            }
        }
        t.n[cls] = n;
    }
}

// The pair tables of every refine radius, built once (the table is a pure function of the
// radius; building it per call cost 1 % of a tracked frame, one call per window size and view).
const PairTable& pair_table(int radius) {
    static const std::array<PairTable, kMaxRefineRadius + 1> tables = [] {
        std::array<PairTable, kMaxRefineRadius + 1> t{};
        for (int r = 2; r <= kMaxRefineRadius; ++r)
            make_pair_table(r, r <= 4 ? SmallLayout::kPW : LargeLayout::kPW, t[size_t(r)]);
        return t;
    }();
    return tables[size_t(radius)];
}

// Exact sums over the pairs: D = J(u) - J(v), G = grad J(u) - grad J(v) (both ~2 grad J).
struct SymSums {
    int64_t gxx = 0, gxy = 0, gyy = 0, gxd = 0, gyd = 0;
};

template <class Lay>
void sym_sums(const Local<Lay>& L, const PairTable& t, int cx2, int cy2, SymSums& s) {
    int64_t gxx = 0, gxy = 0, gyy = 0, gxd = 0, gyd = 0;
    const int cls = (cx2 & 1) | ((cy2 & 1) << 1);
    const int base = Lay::idx(cx2 >> 1, cy2 >> 1);
    const int16_t* ou = t.ou[cls];
    const int16_t* ov = t.ov[cls];
    for (int i = 0; i < t.n[cls]; ++i) {
        const int iu = base + ou[i];
        const int iv = base + ov[i];
        const int64_t d = static_cast<int32_t>(L.j[iu]) - static_cast<int32_t>(L.j[iv]);
        const int64_t gx = L.gx[iu] - L.gx[iv];
        const int64_t gy = L.gy[iu] - L.gy[iv];
        gxx += gx * gx;
        gxy += gx * gy;
        gyy += gy * gy;
        gxd += gx * d;
        gyd += gy * d;
    }
    s = SymSums{gxx, gxy, gyy, gxd, gyd};
}

// At the final centre only: sum D^2 and the energy of J over the window's 2n pixels.
struct SymStats {
    int64_t dd = 0, sj = 0, sjj = 0;
    int32_t n = 0;
};

template <class Lay>
void sym_stats(const Local<Lay>& L, const PairTable& t, int cx2, int cy2, SymStats& s) {
    s = SymStats{};
    const int cls = (cx2 & 1) | ((cy2 & 1) << 1);
    const int base = Lay::idx(cx2 >> 1, cy2 >> 1);
    for (int i = 0; i < t.n[cls]; ++i) {
        const int64_t ju = L.j[base + t.ou[cls][i]];
        const int64_t jv = L.j[base + t.ov[cls][i]];
        s.dd += (ju - jv) * (ju - jv);
        s.sj += ju + jv;
        s.sjj += ju * ju + jv * jv;
    }
    s.n = t.n[cls];
}

// Gauss-Newton step from centre c: D ~ -G.delta / 12, so delta = -12 (sum G G^T)^-1 sum G D [px].
bool solve_step(const SymSums& s, double& dx, double& dy) {
    const double a = static_cast<double>(s.gxx);
    const double b = static_cast<double>(s.gxy);
    const double c = static_cast<double>(s.gyy);
    const double det = a * c - b * b;
    if (!(det > 0.0))
        return false;
    const double bx = static_cast<double>(s.gxd);
    const double by = static_cast<double>(s.gyd);
    dx = -12.0 * (c * bx - b * by) / det;
    dy = -12.0 * (a * by - b * bx) / det;
    return true;
}

inline int round_half_up(double v) {
    return static_cast<int>(std::floor(v + 0.5));
}

// Refines the corner near the response peak (x, y); q is relative to the peak [px].
template <class Lay>
XCornerReject refine_symmetric(const cv::Mat& img, int x, int y, const PairTable& t,
                               const XCornerParams& p, double& qx, double& qy) {
    const ptrdiff_t step = static_cast<ptrdiff_t>(img.step[0]);
    const uint8_t* peak = img.ptr<uint8_t>(y) + x;
    const int w = img.cols;
    Local<Lay> L;
    int ox = 0;  // patch centre relative to the peak [px]
    int oy = 0;
    build_local(peak, step, x, w - 1 - x, p.refine_radius_px, L);
    int cx2 = 0;  // symmetry centre relative to the patch centre [half px]
    int cy2 = 0;
    int px2 = 1 << 20;  // the centre before the last one (a 2-cycle ends the iteration)
    int py2 = 1 << 20;
    double dx = 0.0;
    double dy = 0.0;
    SymSums s;
    for (int it = 0;; ++it) {
        sym_sums(L, t, cx2, cy2, s);
        if (!solve_step(s, dx, dy))
            return XCornerReject::not_two_edges;
        const double lx = 0.5 * cx2 + dx;
        const double ly = 0.5 * cy2 + dy;
        if (!(std::fabs(ox + lx) <= kMaxDrift_px && std::fabs(oy + ly) <= kMaxDrift_px))
            return XCornerReject::no_convergence;
        int nx2 = round_half_up(2.0 * lx);
        int ny2 = round_half_up(2.0 * ly);
        if (std::abs(nx2) > 2 || std::abs(ny2) > 2) {
            // Left the patch's +-1 px: move the patch under the estimate (integer shift).
            const int sx = round_half_up(lx);
            const int sy = round_half_up(ly);
            ox += sx;
            oy += sy;
            build_local(peak + oy * step + ox, step, x + ox, w - 1 - x - ox, p.refine_radius_px, L);
            nx2 -= 2 * sx;
            ny2 -= 2 * sy;
            px2 = 1 << 20;
            py2 = 1 << 20;
        } else if ((nx2 == cx2 && ny2 == cy2) || (nx2 == px2 && ny2 == py2)) {
            // The nearest centre is this one, or two neighbouring centres each point at the
            // other (q between them: the secant step below settles it).
            break;
        } else {
            px2 = cx2;
            py2 = cy2;
        }
        if (it == 7)
            return XCornerReject::no_convergence;
        cx2 = nx2;
        cy2 = ny2;
    }
    qx = ox + 0.5 * cx2 + dx;
    qy = oy + 0.5 * cy2 + dy;
    // Two edge directions: 4 det / trace^2 = sin^2 of the angle between two equal edges' normals.
    const double a = static_cast<double>(s.gxx);
    const double b = static_cast<double>(s.gxy);
    const double c = static_cast<double>(s.gyy);
    const double tr = a + c;
    if (4000.0 * (a * c - b * b) < static_cast<double>(p.min_isotropy_permille) * (tr * tr))
        return XCornerReject::not_two_edges;
    // Residual of the symmetric model, sum (D + G.delta/12)^2, over the patch's energy.
    const double ux = dx / 12.0;
    const double uy = dy / 12.0;
    SymStats st;
    sym_stats(L, t, cx2, cy2, st);
    const double resid = static_cast<double>(st.dd) +
                         2.0 * (ux * static_cast<double>(s.gxd) + uy * static_cast<double>(s.gyd)) +
                         (ux * ux * a + 2.0 * ux * uy * b + uy * uy * c);
    const double sj = static_cast<double>(st.sj);
    const double energy = static_cast<double>(st.sjj) - sj * sj / (2.0 * st.n);
    if (!(energy > 0.0) || 1000.0 * resid > static_cast<double>(p.max_asymmetry_permille) * energy)
        return XCornerReject::asymmetric;

    // Secant step: the half-pixel lattice quantises the centre and the discrete gradient is a
    // few per cent off, so delta(c) = M (q - c) with M ~ I. Estimate M from the neighbouring
    // centres towards q and solve delta = 0.
    const int sx = dx >= 0.0 ? 1 : -1;
    const int sy = dy >= 0.0 ? 1 : -1;
    double dx1, dy1, dx2, dy2;
    SymSums s1;
    sym_sums(L, t, cx2 + sx, cy2, s1);
    if (!solve_step(s1, dx1, dy1))
        return XCornerReject::none;
    sym_sums(L, t, cx2, cy2 + sy, s1);
    if (!solve_step(s1, dx2, dy2))
        return XCornerReject::none;
    // Columns of M: (delta(c) - delta(c + h)) / h with h = +-1/2 px.
    const double m00 = (dx - dx1) * (2.0 * sx);
    const double m10 = (dy - dy1) * (2.0 * sx);
    const double m01 = (dx - dx2) * (2.0 * sy);
    const double m11 = (dy - dy2) * (2.0 * sy);
    const double mdet = m00 * m11 - m01 * m10;
    if (!(mdet > 0.5 && mdet < 2.0))
        return XCornerReject::none;  // keep the Gauss-Newton estimate
    const double ex = (m11 * dx - m01 * dy) / mdet;
    const double ey = (m00 * dy - m10 * dx) / mdet;
    const double rx = ox + 0.5 * cx2 + ex;
    const double ry = oy + 0.5 * cy2 + ey;
    if (std::fabs(rx - qx) <= 0.5 && std::fabs(ry - qy) <= 0.5 && std::fabs(rx) <= kMaxDrift_px &&
        std::fabs(ry) <= kMaxDrift_px) {
        qx = rx;
        qy = ry;
    }
    return XCornerReject::none;
}

// Checks and refines the candidate at integer (x, y), which must be refine_margin() inside.
XCornerReject verify_and_refine(const cv::Mat& img, int x, int y, int32_t response,
                                const Ring& ring, const PairTable& pairs, const XCornerParams& p,
                                XCorner& out) {
    double qx = 0.0;
    double qy = 0.0;
    const XCornerReject rr = p.refine_radius_px <= 4
                                 ? refine_symmetric<SmallLayout>(img, x, y, pairs, p, qx, qy)
                                 : refine_symmetric<LargeLayout>(img, x, y, pairs, p, qx, qy);
    if (rr != XCornerReject::none)
        return rr;
    // The ring checks around the refined point: the response peak can sit a pixel or two off a
    // corner whose squares do not quite touch, and rings off-centre see skewed sectors.
    const int32_t x_q8 = x * kXCornerPosScale + round_half_up(qx * kXCornerPosScale);
    const int32_t y_q8 = y * kXCornerPosScale + round_half_up(qy * kXCornerPosScale);
    RingInfo info;
    const XCornerReject r = check_ring(img, x_q8, y_q8, ring, p, info);
    if (r != XCornerReject::none)
        return r;
    out.x_q8 = x_q8;
    out.y_q8 = y_q8;
    out.position_px = cv::Point2f(static_cast<float>(out.x_q8) / kXCornerPosScale,
                                  static_cast<float>(out.y_q8) / kXCornerPosScale);
    out.response = response;
    out.contrast = info.contrast;
    out.axis_angle[0] = info.axis[0];
    out.axis_angle[1] = info.axis[1];
    out.bright_angle = info.bright;
    out.polarity = info.polarity;
    return XCornerReject::none;
}

Status check_image(const cv::Mat& gray8) {
    if (gray8.empty() || gray8.type() != CV_8UC1)
        return make_error(Errc::invalid_argument, "xcorner: image must be a non-empty CV_8UC1");
    return {};
}

}  // namespace

const char* xcorner_reject_name(XCornerReject r) {
    switch (r) {
        case XCornerReject::none:
            return "none";
        case XCornerReject::outside_image:
            return "outside image";
        case XCornerReject::low_response:
            return "low response";
        case XCornerReject::sectors:
            return "sectors";
        case XCornerReject::not_two_edges:
            return "not two edges";
        case XCornerReject::no_convergence:
            return "no convergence";
        case XCornerReject::asymmetric:
            return "asymmetric";
    }
    return "unknown";
}

Status validate_xcorner_params(const XCornerParams& p) {
    auto bad = [](const char* what) {
        return make_error(Errc::invalid_argument, std::string("xcorner params: ") + what);
    };
    if (p.ring_radius_px != 3 && p.ring_radius_px != 5 && p.ring_radius_px != 10)
        return bad("ring_radius_px must be 3, 5 or 10");
    if (p.nms_radius_px < 1 || p.nms_radius_px > 8)
        return bad("nms_radius_px must be in 1..8");  // the window stays inside the margin
    if (p.relative_threshold_permille < 0 || p.relative_threshold_permille > 1000)
        return bad("relative_threshold_permille must be in 0..1000");
    if (p.refine_radius_px < 2 || p.refine_radius_px > kMaxRefineRadius)
        return bad("refine_radius_px must be in 2..6");
    if (p.ring_radius_px == 3 && p.refine_radius_px > kMaxRefineRadiusRing3)
        return bad(
            "refine_radius_px must be in 2..3 with ring_radius_px 3 (the symmetry window "
            "no wider than the ring; see xcorner_params_for_ring_radius)");
    if (p.min_sector_contrast < 0 || p.min_sector_contrast > 255)
        return bad("min_sector_contrast must be in 0..255");
    if (p.min_sector_balance_permille < 0 || p.min_sector_balance_permille > 1000 ||
        p.min_inner_radial_permille < 0 || p.min_outer_radial_permille < 0 ||
        p.max_outer_radial_permille < p.min_outer_radial_permille || p.min_isotropy_permille < 0 ||
        p.min_isotropy_permille > 1000 || p.max_asymmetry_permille < 0)
        return bad("per-mille parameters out of range");
    if (p.max_opposite_error < 0 || p.max_opposite_error > kBinaryAngleTurn / 2 ||
        p.max_inner_bend < 0 || p.max_inner_bend > kBinaryAngleTurn / 2 || p.max_outer_bend < 0 ||
        p.max_outer_bend > kBinaryAngleTurn / 2 || p.max_inner_outer_bend < 0 ||
        p.max_inner_outer_bend > kBinaryAngleTurn / 2)
        return bad("max_opposite_error and the bends must be in 0..32768");
    return {};
}

XCornerParams xcorner_params_for_ring_radius(int ring_radius_px, const XCornerParams& base) {
    XCornerParams p = base;
    p.ring_radius_px = ring_radius_px;
    if (ring_radius_px == 3) {
        p.refine_radius_px = std::min(p.refine_radius_px, kMaxRefineRadiusRing3);
        p.nms_radius_px = std::min(p.nms_radius_px, 2);
        p.min_response = p.min_response / 4 * 3;  // blur takes more off a ring this close
    }
    return p;
}

int xcorner_ring_radius_for_square_px(float short_side_px) {
    return short_side_px < kXCornerSmallRingBelowPx ? 3 : 5;
}

Status xcorner_response_map(const cv::Mat& gray8, int ring_radius_px, cv::Mat& response16s) {
    if (Status s = check_image(gray8); !s)
        return s;
    if (ring_radius_px != 3 && ring_radius_px != 5 && ring_radius_px != 10)
        return make_error(Errc::invalid_argument, "xcorner: ring radius must be 3, 5 or 10");
    response16s.create(gray8.size(), CV_16SC1);
    response16s.setTo(0);
    const Ring ring = make_ring(ring_radius_px, static_cast<ptrdiff_t>(gray8.step[0]));
    const int b = ring_radius_px + 1;
    for (int y = b; y < gray8.rows - b; ++y)
        if (b < gray8.cols - b)
            response_row(gray8.ptr<uint8_t>(y), ring, b, gray8.cols - b,
                         response16s.ptr<int16_t>(y));
    return {};
}

Status detect_xcorners(const cv::Mat& gray8, const XCornerParams& p, std::vector<XCorner>& out,
                       XCornerWorkspace& ws) {
    out.clear();
    if (Status s = check_image(gray8); !s)
        return s;
    if (Status s = validate_xcorner_params(p); !s)
        return s;
    const int w = gray8.cols;
    const int h = gray8.rows;
    const int b = p.ring_radius_px + 1;  // the ring and the centre cross fit
    const int margin = refine_margin(p);
    if (w <= 2 * margin || h <= 2 * margin)
        return {};
    const Ring ring = make_ring(p.ring_radius_px, static_cast<ptrdiff_t>(gray8.step[0]));
    const int n = p.nms_radius_px;
    // Rolling window of response rows: the 2n + 1 of the suppression window and the next one
    // (the sparse pass needs the even row below an odd row first).
    const int nrows = 2 * n + 2;
    constexpr int16_t kNone = std::numeric_limits<int16_t>::min();
    const int x0 = b, x1 = w - b;  // response columns
    const int nblocks = x1 - x0 >= kLanes ? (x1 - x0 + kLanes - 1) / kLanes : 0;
    ws.rows.assign(static_cast<size_t>(nrows) * w, kNone);
    ws.block_max.assign(static_cast<size_t>(nrows) * std::max(nblocks, 1), kNone);
    ws.peaks.clear();
    auto slot = [&](int y) { return ws.rows.data() + static_cast<size_t>(y % nrows) * w; };
    auto bmax = [&](int y) {
        return ws.block_max.data() + static_cast<size_t>(y % nrows) * std::max(nblocks, 1);
    };
    auto block_x = [&](int j) { return std::min(x0 + j * kLanes, x1 - kLanes); };
    const int32_t thr = std::max<int32_t>(p.min_response, std::numeric_limits<int16_t>::min() + 1);
    // Radius 3's peaks are narrower (a pixel off one can keep less than a third of it): a lower
    // bar for the rows between.
    const int32_t pre_thr = p.ring_radius_px == 3 ? thr / 8 : thr / 3;
    const bool sparse = !p.dense_response && nblocks > 0;
    // Even rows (from b) in full, with each 16-pixel block's maximum.
    auto full_row = [&](int y) {
        int16_t* row = slot(y);
        response_row(gray8.ptr<uint8_t>(y), ring, x0, x1, row);
        int16_t* bm = bmax(y);
        for (int j = 0; j < nblocks; ++j)
            bm[j] = block_max(row + block_x(j));
    };
    // Odd rows: only the blocks next to a block of the row above or below reaching pre_thr (a
    // corner's response peak is a few pixels across; at a pixel off it, still over a third).
    auto sparse_row = [&](int y, bool below) {
        int16_t* row = slot(y);
        const uint8_t* src = gray8.ptr<uint8_t>(y);
        const int16_t* up = bmax(y - 1);
        const int16_t* dn = bmax(y + 1);
        int done = x0;  // the last block overlaps the one before: keep what that computed
        for (int j = 0; j < nblocks; ++j) {
            const int xs = block_x(j);
            if (up[j] >= pre_thr || (below && dn[j] >= pre_thr))
                response_lanes<kLanes>(src + xs, ring, row + xs);
            else
                std::fill(row + std::max(xs, done), row + xs + kLanes, kNone);
            done = xs + kLanes;
        }
    };

    int full_done = b - 1;  // last even row computed
    for (int y = b; y < h - b + n; ++y) {
        if (y >= h - b) {
            std::fill(slot(y), slot(y) + w, kNone);
        } else if (!sparse) {
            response_row(gray8.ptr<uint8_t>(y), ring, x0, x1, slot(y));
        } else if (((y - b) & 1) == 0) {
            if (full_done < y)
                full_row(y);
            full_done = y;
        } else {
            const bool below = y + 1 < h - b;
            if (below && full_done < y + 1) {
                full_row(y + 1);
                full_done = y + 1;
            }
            sparse_row(y, below);
        }
        const int yc = y - n;
        if (yc < margin || yc >= h - margin)
            continue;
        const int16_t* rc = slot(yc);
        for (int xb = margin; xb < w - margin; xb += kLanes) {
            const int xe = std::min(xb + kLanes, w - margin);
            if (xe - xb == kLanes && block_max(rc + xb) < thr)
                continue;  // nothing above threshold in these 16
            for (int x = xb; x < xe; ++x) {
                const int16_t r = rc[x];
                if (r < thr)
                    continue;
                // Maximum of the window; on a plateau the first pixel in raster order wins.
                bool peak = true;
                for (int dy = -n; dy <= n && peak; ++dy) {
                    const int16_t* rr = slot(yc + dy);
                    for (int dx = -n; dx <= n; ++dx) {
                        const int16_t q = rr[x + dx];
                        const bool before = dy < 0 || (dy == 0 && dx < 0);
                        if (q > r || (before && q == r)) {
                            peak = false;
                            break;
                        }
                    }
                }
                if (peak)
                    ws.peaks.push_back(XCornerPeak{x, yc, r});
            }
        }
    }

    int32_t max_r = 0;
    for (const XCornerPeak& pk : ws.peaks)
        max_r = std::max(max_r, pk.response);
    const int32_t rel =
        static_cast<int32_t>(static_cast<int64_t>(max_r) * p.relative_threshold_permille / 1000);
    const int32_t final_thr = std::max(p.min_response, rel);

    const PairTable& pairs = pair_table(p.refine_radius_px);
    ws.refined.clear();
    for (const XCornerPeak& pk : ws.peaks) {
        if (pk.response < final_thr)
            continue;
        XCorner xc;
        if (verify_and_refine(gray8, pk.x, pk.y, pk.response, ring, pairs, p, xc) ==
            XCornerReject::none)
            ws.refined.push_back(xc);
    }

    // Two peaks that refined onto the same corner (within 1 px): keep the stronger (the first on
    // a tie). Peaks are in raster order, so only a few rows back need looking at.
    const int32_t back_q8 = (2 * n + 4) * kXCornerPosScale;
    const int64_t near2 = static_cast<int64_t>(kXCornerPosScale) * kXCornerPosScale;
    for (size_t i = 0; i < ws.refined.size(); ++i) {
        XCorner& ci = ws.refined[i];
        for (size_t j = i; j-- > 0;) {
            XCorner& cj = ws.refined[j];
            if (cj.response < 0)
                continue;  // already dropped
            if (ci.y_q8 - cj.y_q8 > back_q8)
                break;
            const int64_t ddx = ci.x_q8 - cj.x_q8;
            const int64_t ddy = ci.y_q8 - cj.y_q8;
            if (ddx * ddx + ddy * ddy < near2) {
                if (ci.response > cj.response)
                    cj.response = -1;
                else
                    ci.response = -1;
                if (ci.response < 0)
                    break;
            }
        }
    }
    for (const XCorner& c : ws.refined)
        if (c.response >= 0)
            out.push_back(c);
    return {};
}

Status detect_xcorners(const cv::Mat& gray8, const XCornerParams& params,
                       std::vector<XCorner>& out) {
    XCornerWorkspace ws;
    return detect_xcorners(gray8, params, out, ws);
}

// The strongest response in the window [x0, x1] x [y0, y1] (first in raster order on a tie).
// Lane blocks of kLanes pixels along each row where they fit in the image: cheaper than scalar
// rings (a window wider than one block takes another block, or scalar rings for a few pixels).
struct WindowPeak {
    int x = 0, y = 0;
    int32_t response = std::numeric_limits<int32_t>::min();
};
// lane_end: a block at x needs x + kLanes <= lane_end (its ring inside the image).
WindowPeak window_peak(const cv::Mat& gray8, const Ring& ring, int lane_end, int x0, int x1, int y0,
                       int y1, int16_t* lanes) {
    WindowPeak best{x0, y0};
    for (int y = y0; y <= y1; ++y) {
        const uint8_t* row = gray8.ptr<uint8_t>(y);
        for (int xs = x0; xs <= x1; xs += kLanes) {
            const int xe = std::min(x1, xs + kLanes - 1);
            // (A remainder of a few pixels costs less in scalar rings than a whole block.)
            if (xe - xs >= 4 && xs + kLanes <= lane_end) {
                response_lanes<kLanes>(row + xs, ring, lanes);
                // Lanes past the window cannot win; the block's maximum (a vector reduction)
                // decides whether its pixels need looking at, the first of them wins a tie.
                for (int k = xe - xs + 1; k < kLanes; ++k)
                    lanes[k] = std::numeric_limits<int16_t>::min();
                const int32_t m = block_max(lanes);
                if (m > best.response) {
                    int k = 0;
                    while (lanes[k] != m)
                        ++k;
                    best = {xs + k, y, m};
                }
                continue;
            }
            for (int x = xs; x <= xe; ++x) {
                const int32_t r = response_at(row + x, ring);
                if (r > best.response)
                    best = {x, y, r};
            }
        }
    }
    return best;
}

// The near window's radius [px]: a 5 x 5 window whose inner 3 x 3 holds the corner when the
// prediction is within a pixel of it.
constexpr int kNearRadius_px = 2;

// One prediction's search in img over the window [x0, x1] x [y0, y1] (inside img's margin), pr
// and the window in img's coordinates.
void refine_one(const cv::Mat& img, const Ring& ring, const PairTable& pairs,
                const XCornerParams& p, cv::Point2f pr, int search_radius_px, int x0, int x1,
                int y0, int y1, int16_t* lanes, XCornerFix& fix) {
    const int lane_end = img.cols - p.ring_radius_px - 1;
    const int px = static_cast<int>(std::floor(pr.x + 0.5f));
    const int py = static_cast<int>(std::floor(pr.y + 0.5f));
    // First the strongest response within kNearRadius_px of the prediction: where it is a
    // local maximum (not on that small window's edge) and verifies, it is the corner (a
    // prediction that good is the rule from the second tracked frame on; the small window
    // is 5 rows of one lane block, the whole one 7 to 17 rows). Otherwise the strongest in the
    // whole window, as before: on the tracker's takes the two pick the same corner.
    WindowPeak near{};
    bool near_tried = false;
    XCornerReject near_reason = XCornerReject::none;
    if (search_radius_px > kNearRadius_px) {
        const int nx0 = std::max(px - kNearRadius_px, x0);
        const int nx1 = std::min(px + kNearRadius_px, x1);
        const int ny0 = std::max(py - kNearRadius_px, y0);
        const int ny1 = std::min(py + kNearRadius_px, y1);
        if (nx0 <= nx1 && ny0 <= ny1) {
            near = window_peak(img, ring, lane_end, nx0, nx1, ny0, ny1, lanes);
            if (near.x > nx0 && near.x < nx1 && near.y > ny0 && near.y < ny1 &&
                near.response >= p.min_response) {
                near_tried = true;
                XCorner xc;
                near_reason =
                    verify_and_refine(img, near.x, near.y, near.response, ring, pairs, p, xc);
                if (near_reason == XCornerReject::none) {
                    fix.reason = XCornerReject::none;
                    fix.found = true;
                    fix.corner = xc;
                    return;
                }
            }
        }
    }
    const WindowPeak peak = window_peak(img, ring, lane_end, x0, x1, y0, y1, lanes);
    fix.corner.x_q8 = peak.x * kXCornerPosScale;
    fix.corner.y_q8 = peak.y * kXCornerPosScale;
    fix.corner.position_px = cv::Point2f(static_cast<float>(peak.x), static_cast<float>(peak.y));
    fix.corner.response = peak.response;
    if (peak.response < p.min_response) {
        fix.reason = XCornerReject::low_response;
        return;
    }
    if (near_tried && near.x == peak.x && near.y == peak.y) {
        fix.reason = near_reason;  // the same peak, checked already
        return;
    }
    XCorner xc;
    fix.reason = verify_and_refine(img, peak.x, peak.y, peak.response, ring, pairs, p, xc);
    if (fix.reason == XCornerReject::none) {
        fix.found = true;
        fix.corner = xc;
    }
}

// Near the image border (within refine_margin) the search runs on a copy of its neighbourhood
// whose outside is the image mirrored (BORDER_REFLECT_101; BORDER_ISOLATED: an image that is a
// view into a larger buffer, one camera's half, is mirrored too, its neighbour never read): the
// response ring and the symmetry
// window still lie on real pixels (the window is kept ring_radius_px + 1 inside the image, and the
// corner must end up ring_radius_px inside), only the verification's outer ring and the smoothing
// reach the mirror. A corner 6-12 px from the border (the arm leaving the frame) is then still
// tracked; mirrored, its squares continue as they would.
constexpr int kMaxBorderPatch = 2 * 32 + 1 + 2 * 20;  // window + 2 margins (ring 10: 18)

Status refine_xcorners(const cv::Mat& gray8, const std::vector<cv::Point2f>& predicted_px,
                       int search_radius_px, std::vector<XCornerFix>& out, const XCornerParams& p) {
    out.clear();
    if (Status s = check_image(gray8); !s)
        return s;
    if (Status s = validate_xcorner_params(p); !s)
        return s;
    if (search_radius_px < 0 || search_radius_px > 32)
        return make_error(Errc::invalid_argument, "xcorner: search_radius_px must be in 0..32");
    out.resize(predicted_px.size());
    const int w = gray8.cols;
    const int h = gray8.rows;
    const int margin = refine_margin(p);
    const int inner = p.ring_radius_px + 1;  // the response ring's pixels inside the image
    const Ring ring = make_ring(p.ring_radius_px, static_cast<ptrdiff_t>(gray8.step[0]));
    const PairTable& pairs = pair_table(p.refine_radius_px);
    int16_t lanes[kLanes];
    // One buffer per thread, made once: a border patch allocates nothing per frame.
    thread_local cv::Mat patch_buf;
    for (size_t i = 0; i < predicted_px.size(); ++i) {
        XCornerFix& fix = out[i];
        fix = XCornerFix{};
        const cv::Point2f pr = predicted_px[i];
        fix.corner.position_px = pr;
        if (!(std::isfinite(pr.x) && std::isfinite(pr.y)) || std::fabs(pr.x) > 1e6f ||
            std::fabs(pr.y) > 1e6f)
            continue;  // outside_image
        const int px = static_cast<int>(std::floor(pr.x + 0.5f));
        const int py = static_cast<int>(std::floor(pr.y + 0.5f));
        const int x0 = std::max(px - search_radius_px, margin);
        const int x1 = std::min(px + search_radius_px, w - margin - 1);
        const int y0 = std::max(py - search_radius_px, margin);
        const int y1 = std::min(py + search_radius_px, h - margin - 1);
        const bool clipped = x0 != px - search_radius_px || x1 != px + search_radius_px ||
                             y0 != py - search_radius_px || y1 != py + search_radius_px;
        if (!clipped) {
            refine_one(gray8, ring, pairs, p, pr, search_radius_px, x0, x1, y0, y1, lanes, fix);
            continue;
        }
        // The window as far as the ring stays inside the image.
        const int bx0 = std::max(px - search_radius_px, inner);
        const int bx1 = std::min(px + search_radius_px, w - inner - 1);
        const int by0 = std::max(py - search_radius_px, inner);
        const int by1 = std::min(py + search_radius_px, h - inner - 1);
        if (bx0 > bx1 || by0 > by1)
            continue;                                    // outside_image
        const int ox = bx0 - margin, oy = by0 - margin;  // patch origin in the image
        const int pw = bx1 - bx0 + 1 + 2 * margin, ph = by1 - by0 + 1 + 2 * margin;
        if (pw > kMaxBorderPatch || ph > kMaxBorderPatch || w <= margin || h <= margin)
            continue;  // outside_image
        const int sx0 = std::max(ox, 0), sy0 = std::max(oy, 0);
        const int sx1 = std::min(ox + pw, w), sy1 = std::min(oy + ph, h);
        if (patch_buf.empty())
            patch_buf.create(kMaxBorderPatch, kMaxBorderPatch, CV_8UC1);
        cv::Mat patch = patch_buf(cv::Rect(0, 0, pw, ph));
        cv::copyMakeBorder(gray8(cv::Rect(sx0, sy0, sx1 - sx0, sy1 - sy0)), patch, sy0 - oy,
                           oy + ph - sy1, sx0 - ox, ox + pw - sx1,
                           cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
        const Ring patch_ring = make_ring(p.ring_radius_px, static_cast<ptrdiff_t>(patch.step[0]));
        refine_one(patch, patch_ring, pairs, p, pr - cv::Point2f(float(ox), float(oy)),
                   search_radius_px, bx0 - ox, bx1 - ox, by0 - oy, by1 - oy, lanes, fix);
        fix.corner.x_q8 += ox * kXCornerPosScale;
        fix.corner.y_q8 += oy * kXCornerPosScale;
        fix.corner.position_px += cv::Point2f(float(ox), float(oy));
        const cv::Point2f c = fix.corner.position_px;
        if (fix.found && (c.x < p.ring_radius_px || c.y < p.ring_radius_px ||
                          c.x > w - 1 - p.ring_radius_px || c.y > h - 1 - p.ring_radius_px)) {
            fix.found = false;  // it drifted onto its mirror image
            fix.reason = XCornerReject::outside_image;
        }
    }
    return {};
}

namespace {

// atan(2^-k) in binary angle units (65536 per turn), k = 0..17.
constexpr double kAtan[18] = {8192,
                              4836.0199831693972,
                              2555.220144205638,
                              1297.0696428934118,
                              651.05180444396228,
                              325.84328228337336,
                              162.96140075664715,
                              81.485673059770022,
                              40.743458200423646,
                              20.371806811697041,
                              10.185913119867548,
                              5.0929577741887586,
                              2.5464790388763334,
                              1.2732395384109136,
                              0.63661977157705019,
                              0.31830988608497429,
                              0.15915494307954328,
                              0.079577471544403658};

// atan2(y, x) as a binary angle in [0, 65536), by CORDIC vectoring: adds, halvings and the table,
// so it is the same bits on every target (no library maths). Error < 0.2 units.
uint16_t binary_angle_of(double x, double y) {
    double a = 0;
    if (x < 0)  // rotate by a half turn into the right half-plane
        x = -x, y = -y, a = 32768;
    double t = 1;
    for (int k = 0; k < 18; ++k, t *= 0.5) {
        const double nx = y > 0 ? x + y * t : x - y * t;
        const double ny = y > 0 ? y - x * t : y + x * t;
        a += y > 0 ? kAtan[k] : -kAtan[k];
        x = nx, y = ny;
    }
    long q = std::lround(a);
    q %= 65536;
    if (q < 0)
        q += 65536;
    return static_cast<uint16_t>(q);
}

// Bilinear interpolation of gray8 at pixel (x0, y0) plus (fx, fy) / 256, times 65536 (unrounded);
// (x0, y0) inside the image, its right and lower neighbours clamped to it.
int bilinear_x65536(const cv::Mat& gray8, int x0, int y0, int fx, int fy) {
    const int x1 = std::min(x0 + 1, gray8.cols - 1), y1 = std::min(y0 + 1, gray8.rows - 1);
    const uint8_t* r0 = gray8.ptr<uint8_t>(y0);
    const uint8_t* r1 = gray8.ptr<uint8_t>(y1);
    return (r0[x0] * (256 - fx) + r0[x1] * fx) * (256 - fy) +
           (r1[x0] * (256 - fx) + r1[x1] * fx) * fy;
}

// A canonical direction (binary angle) mapped by the columns (u, v) into the image: its unit
// vector by CORDIC in rotation mode (the same table), mapped, then measured as above.
uint16_t map_angle(uint16_t canonical, const cv::Point2d& u, const cv::Point2d& v) {
    double target = double(canonical), x = 1, y = 0;
    if (target >= 16384 && target < 49152)
        x = -1, target -= 32768;
    else if (target >= 49152)
        target -= 65536;
    double a = 0, t = 1;
    for (int k = 0; k < 18; ++k, t *= 0.5) {
        const bool up = a < target;
        const double nx = up ? x - y * t : x + y * t;
        const double ny = up ? y + x * t : y - x * t;
        a += up ? kAtan[k] : -kAtan[k];
        x = nx, y = ny;
    }
    return binary_angle_of(u.x * x + v.x * y, u.y * x + v.y * y);
}

}  // namespace

Status refine_xcorners_affine(const cv::Mat& gray8,
                              const std::vector<XCornerAffinePrediction>& predicted,
                              int canonical_square_px, int search_radius_px,
                              std::vector<XCornerFix>& out, const XCornerParams& p) {
    out.clear();
    if (Status s = check_image(gray8); !s)
        return s;
    if (Status s = validate_xcorner_params(p); !s)
        return s;
    if (canonical_square_px < 8 || canonical_square_px > 64)
        return make_error(Errc::invalid_argument, "xcorner: canonical_square_px must be in 8..64");
    if (search_radius_px < 0 || search_radius_px > canonical_square_px / 2)
        return make_error(Errc::invalid_argument,
                          "xcorner: search_radius_px must be in 0..canonical_square_px/2");
    out.resize(predicted.size());
    const int R = search_radius_px + refine_margin(p) + 1;  // patch half-width [canonical px]
    const int side = 2 * R + 1;
    thread_local cv::Mat patch;
    patch.create(side, side, CV_8UC1);
    thread_local std::vector<cv::Point2f> centre(1);
    thread_local std::vector<XCornerFix> one;
    centre[0] = cv::Point2f(float(R), float(R));
    const int w = gray8.cols, h = gray8.rows;
    for (size_t i = 0; i < predicted.size(); ++i) {
        XCornerFix& fix = out[i];
        fix = XCornerFix{};
        const XCornerAffinePrediction& pr = predicted[i];
        fix.corner.position_px = pr.position_px;
        const cv::Point2d c(pr.position_px), u(pr.square_u_px), v(pr.square_v_px);
        const double det = u.x * v.y - u.y * v.x;
        if (!(std::isfinite(c.x) && std::isfinite(c.y) && std::isfinite(det)) ||
            std::fabs(c.x) > 1e6 || std::fabs(c.y) > 1e6 || std::fabs(det) < 4.0 || c.x < 0 ||
            c.y < 0 || c.x > w - 1 || c.y > h - 1)
            continue;  // outside_image
        // Never shrink a side: the canonical square is at least the longer side (up to 64 px).
        const double longer = std::sqrt(std::max(u.x * u.x + u.y * u.y, v.x * v.x + v.y * v.y));
        if (!(longer <= 64.0))
            continue;  // outside_image
        const double inv_s = 1.0 / std::max(double(canonical_square_px), std::ceil(longer));
        // Canonical pixel (col, row) sits at c + (u (col - R) + v (row - R)) / S in the image,
        // sampled bilinearly (weights in 1/256); beyond the image, its nearest pixel.
        const cv::Point2d du = u * inv_s, dv = v * inv_s;
        auto sample = [&](double x, double y) {  // bilinear, 1/256 px; the nearest pixel outside
            const long xq = std::lround(std::clamp(x, 0.0, double(w - 1)) * 256.0);
            const long yq = std::lround(std::clamp(y, 0.0, double(h - 1)) * 256.0);
            return bilinear_x65536(gray8, int(xq >> 8), int(yq >> 8), int(xq & 255), int(yq & 255));
        };
        // A quick look first: the four squares around an X, 0.3 of a square out along the
        // diagonals, alternate (most searches here are for corners behind an occluder or the
        // body, flat or an edge, and the patch costs 40x as many samples).
        {
            const cv::Point2d a = (u + v) * 0.3, b = (u - v) * 0.3;
            const int d = sample(c.x + a.x, c.y + a.y) + sample(c.x - a.x, c.y - a.y) -
                          sample(c.x + b.x, c.y + b.y) - sample(c.x - b.x, c.y - b.y);
            if (std::abs(d) < 2 * p.min_sector_contrast * 65536) {
                fix.reason = XCornerReject::low_response;
                continue;
            }
        }
        // In 1/65536 px, stepped along each row in integers (the rows' starts from doubles).
        const int64_t sux = std::llround(du.x * 65536.0), suy = std::llround(du.y * 65536.0);
        const int64_t xmax = int64_t(w - 1) << 16, ymax = int64_t(h - 1) << 16;
        for (int row = 0; row < side; ++row) {
            uint8_t* dst = patch.ptr<uint8_t>(row);
            int64_t xq = std::llround((c.x - du.x * R + dv.x * (row - R)) * 65536.0);
            int64_t yq = std::llround((c.y - du.y * R + dv.y * (row - R)) * 65536.0);
            for (int col = 0; col < side; ++col, xq += sux, yq += suy) {
                const int64_t xc = std::clamp<int64_t>(xq, 0, xmax);
                const int64_t yc = std::clamp<int64_t>(yq, 0, ymax);
                const int v = bilinear_x65536(gray8, int(xc >> 16), int(yc >> 16),
                                              int((xc >> 8) & 255), int((yc >> 8) & 255));
                dst[col] = uint8_t((v + 32768) >> 16);
            }
        }
        if (Status s = refine_xcorners(patch, centre, search_radius_px, one, p); !s)
            return s;
        const XCornerFix& f = one[0];
        fix.reason = f.reason;
        fix.corner.response = f.corner.response;
        const double qx = double(f.corner.x_q8) / kXCornerPosScale - R;
        const double qy = double(f.corner.y_q8) / kXCornerPosScale - R;
        const double ix = c.x + du.x * qx + dv.x * qy, iy = c.y + du.y * qx + dv.y * qy;
        fix.corner.x_q8 = int32_t(std::lround(ix * kXCornerPosScale));
        fix.corner.y_q8 = int32_t(std::lround(iy * kXCornerPosScale));
        fix.corner.position_px = cv::Point2f(float(fix.corner.x_q8) / kXCornerPosScale,
                                             float(fix.corner.y_q8) / kXCornerPosScale);
        if (!f.found)
            continue;
        fix.found = true;
        fix.corner.contrast = f.corner.contrast;
        // The edge lines and the bright bisector, as the image has them.
        uint16_t a0 = uint16_t(map_angle(f.corner.axis_angle[0], u, v) % 32768);
        uint16_t a1 = uint16_t(map_angle(f.corner.axis_angle[1], u, v) % 32768);
        if (a1 < a0)
            std::swap(a0, a1);
        fix.corner.axis_angle[0] = a0, fix.corner.axis_angle[1] = a1;
        // The bisectors of the image's two lines: (a0 + a1) / 2 and a quarter turn off. The
        // bright one lies in the sector the mapped canonical bisector lies in.
        const uint16_t mid = uint16_t((int(a0) + int(a1)) / 2);
        const uint16_t bright = map_angle(f.corner.bright_angle, u, v) % 32768;
        const bool inside = bright > a0 && bright < a1;  // between the lines, not across 0
        fix.corner.bright_angle = inside ? mid : uint16_t((mid + 16384) % 32768);
        fix.corner.polarity = int8_t(fix.corner.bright_angle < 16384 ? 1 : -1);
        if (ix < p.ring_radius_px || iy < p.ring_radius_px || ix > w - 1 - p.ring_radius_px ||
            iy > h - 1 - p.ring_radius_px) {
            fix.found = false;
            fix.reason = XCornerReject::outside_image;
        }
    }
    return {};
}

}  // namespace skincap::core
