// SPDX-License-Identifier: Apache-2.0
// X-corner (checker saddle point) detection and sub-pixel refinement, in integer arithmetic.
//
// 1. Response: the ChESS ring response of Bennett & Lasenby, "ChESS - Quick and robust detection
// of chess-board features" (CVIU 118, 2014): 16 samples I_0..I_15 on a ring of radius 5 px (or
// 10 px for large squares / heavy blur) around every pixel,
//   SR = sum_{n=0..3} |I_n + I_{n+8} - I_{n+4} - I_{n+12}|,  DR = sum_{n=0..7} |I_n - I_{n+8}|,
//   MR = |mean(ring) - mean(centre and its 4 neighbours)|,   R = SR - DR - 16 MR  (the paper's).
// To stay exact in integers (the 5-pixel mean has a 1/5) we report five times the paper's R:
//   response = 5 R = 5 (SR - DR) - |5 sum(ring) - 16 sum(centre cross)|   (int16 throughout),
// and thresholds are in the same units: an ideal corner of contrast C grey levels gives 40 C, a
// straight edge -40 C. Peaks: non-maximum suppression over (2n+1)^2 pixels, absolute and/or
// relative threshold.
// 2. Sub-pixel position by point symmetry: an X-corner is symmetric about its centre q,
// I(q + d) = I(q - d), under any blur, rotation or affine foreshortening. Gauss-Newton on
// sum_d (J(c + d) - J(c - d))^2 over a disc of radius refine_radius_px, J the image smoothed by a
// 5x5 binomial, with c on the half-pixel grid so that c +- d are pixels (no interpolation; exact
// int64 sums), then one secant step between neighbouring half-pixel centres. The gradient tensor
// must have two directions (edges have one) and the residual must be small (T-junctions, blobs).
// 3. Ring checks around the refined point (three rings at 3/5, 1 and 7/5 of the radius, sampled
// bilinearly in 1/256 px): exactly four sign changes on each (rejects edges, blobs, T- and
// L-junctions); two bright and two dark sectors, each pair alike, apart by a minimum contrast;
// the inner and outer rings repeating the ring (an X is constant along rays: rejects smooth blob
// saddles, the saddle-like gaps between letters and strokes); straight boundaries through the
// point (opposite crossings half a turn apart, the same directions on all three rings). The outer
// ring needs squares of ~11 px (radius 5) or ~22 px (radius 10) and more across.
//
// Bit-identical: every stage is integer but the 2x2 solves of step 2, a few IEEE double + - * /
// in source order (correctly rounded; the build has -ffp-contract=off; no library maths, no
// vector reductions), so the output is the same bytes on x86-64 and aarch64. Pure: no threads,
// clocks or allocation beyond the caller's vectors and the workspace.
//
// Coordinates: OpenCV's (x right, y down, integer values at pixel centres), as cv::cornerSubPix.
// Angles: binary angles, 65536 per turn, measured like atan2(dy, dx) in image coordinates (0 = +x,
// 16384 = +y, i.e. clockwise on screen); lines and sector bisectors modulo a half turn, [0, 32768).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

// Fixed-point positions: x_q8 = round(x_px * 256).
inline constexpr int kXCornerPosBits = 8;
inline constexpr int32_t kXCornerPosScale = 1 << kXCornerPosBits;
inline constexpr int32_t kBinaryAngleTurn = 65536;

struct XCornerParams {
    int ring_radius_px = 5;  // 5 (squares >= ~11 px, blur sigma <= ~2 px) or 10 (larger, blurrier)
    // Peaks need response >= max(min_response, relative_threshold_permille / 1000 * strongest peak
    // of the image). Response units: 5 x ChESS R (see above); 40 per grey level of corner contrast.
    int32_t min_response = 600;
    int32_t relative_threshold_permille = 0;  // 0: absolute threshold only
    int nms_radius_px = 3;                    // a peak is the maximum of its (2n+1)^2 window
    // false: the response on every other row, and on the rows between only next to 16-pixel
    // blocks reaching a third of min_response (about half the work); true: every pixel.
    bool dense_response = false;

    // Ring checks (sector contrast in grey levels; the rest per mille).
    int32_t min_sector_contrast = 8;            // darker bright sector - brighter dark sector
    int32_t min_sector_balance_permille = 400;  // that, over brightest - darkest sector
    // Projections of the inner (3/5 radius) and outer (7/5 radius) rings on the ring, per mille.
    int32_t min_inner_radial_permille = 450;
    int32_t min_outer_radial_permille = 750;
    int32_t max_outer_radial_permille = 1600;
    // Straight boundaries through the point [binary angle]: a boundary vs. its opposite minus a
    // half turn (12 deg); the inner (13 deg) and outer (11 deg) rings' boundaries vs. the ring's,
    // and inner vs. outer (15 deg; thin stripes and their steps widen towards the centre).
    int32_t max_opposite_error = 2185;
    int32_t max_inner_bend = 2367;
    int32_t max_outer_bend = 2003;
    int32_t max_inner_outer_bend = 2731;
    int refine_radius_px = 4;              // symmetry window radius, 2..6 [px]
    int32_t min_isotropy_permille = 60;    // 4 det/trace^2 of the gradient tensor (edges: 0)
    int32_t max_asymmetry_permille = 300;  // residual over energy of the symmetric fit
};

// Checks a parameter set (radius 5 or 10, ranges). detect/refine return its error too.
Status validate_xcorner_params(const XCornerParams& params);

struct XCorner {
    cv::Point2f position_px;  // = (x_q8, y_q8) / 256, exactly
    int32_t x_q8 = 0;         // position in 1/256 px (the bit-exact value)
    int32_t y_q8 = 0;
    int32_t response = 0;  // at the integer peak, 5 x ChESS R
    int32_t contrast = 0;  // darker bright sector - brighter dark sector on the ring [grey levels]
    uint16_t axis_angle[2] = {0, 0};  // the two edge lines through the corner, [0, 32768) ascending
    uint16_t bright_angle = 0;        // bisector of the two bright sectors, [0, 32768)
    // Which diagonal is dark: +1 if the bright sectors' bisector lies in [0, 90 deg) (for an
    // axis-aligned checker: top-left and bottom-right squares bright), else -1. Edge neighbours on
    // a checker have opposite polarity, diagonal neighbours the same.
    int8_t polarity = 0;
};

enum class XCornerReject : uint8_t {
    none = 0,
    outside_image,   // prediction or window too close to the border (or not finite)
    low_response,    // best ring response in the window below min_response
    sectors,         // rings are not two bright and two dark sectors of a sharp, straight X
    not_two_edges,   // gradient tensor nearly rank one (an edge) or zero (flat)
    no_convergence,  // sub-pixel solve left its +-3 px range or found no symmetric point
    asymmetric,      // neighbourhood not point-symmetric (T-junction, blob, clutter)
};
const char* xcorner_reject_name(XCornerReject r);

struct XCornerFix {
    bool found = false;
    XCornerReject reason = XCornerReject::outside_image;
    // found: the refined corner. Otherwise position is the best integer pixel of the search window
    // (or the prediction, if none), response its response; the other fields are zero.
    XCorner corner;
};

struct XCornerPeak {  // a non-maximum-suppressed integer peak (internal; in the workspace)
    int32_t x, y, response;
};

// Buffers of detect_xcorners, kept between calls: after the first frame of a size, no allocation.
struct XCornerWorkspace {
    std::vector<int16_t> rows;       // (2 nms + 2) rolling rows of the response
    std::vector<int16_t> block_max;  // their 16-pixel blocks' maxima (sparse response)
    std::vector<XCornerPeak> peaks;
    std::vector<XCorner> refined;
};

// Full-image detection. gray8: CV_8UC1 (any step). out is cleared and filled in raster order of the
// integer peaks; peaks closer than max(refine_radius_px + 8, 11 or 18 for ring radius 5 or 10) to
// the border are not reported.
Status detect_xcorners(const cv::Mat& gray8, const XCornerParams& params, std::vector<XCorner>& out,
                       XCornerWorkspace& ws);
Status detect_xcorners(const cv::Mat& gray8, const XCornerParams& params,
                       std::vector<XCorner>& out);  // with a temporary workspace

// Local refinement for a tracker: for each prediction, the strongest ring response within
// +-search_radius_px (a square window around the rounded prediction) is checked and refined as in
// detection. out is resized to predicted_px.size(), one fix per prediction, in order.
Status refine_xcorners(const cv::Mat& gray8, const std::vector<cv::Point2f>& predicted_px,
                       int search_radius_px, std::vector<XCornerFix>& out,
                       const XCornerParams& params = XCornerParams{});

// The dense response (CV_16SC1, same size; 0 within ring_radius_px + 1 of the border). For tests
// and pictures; detection does not build it.
Status xcorner_response_map(const cv::Mat& gray8, int ring_radius_px, cv::Mat& response16s);

// Binary angle to radians (for display; the integer is the exact value).
inline float binary_angle_rad(uint16_t a) {
    return static_cast<float>(a) * (6.28318530717958647692f / kBinaryAngleTurn);
}

}  // namespace skincap::core
