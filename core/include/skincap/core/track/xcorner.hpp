// SPDX-License-Identifier: Apache-2.0
// X-corner (checker saddle point) detection and sub-pixel refinement, in integer arithmetic.
//
// 1. Response: the ChESS ring response of Bennett & Lasenby, "ChESS - Quick and robust detection
// of chess-board features" (CVIU 118, 2014): 16 samples I_0..I_15 on a ring of radius 5 px (or
// 10 px for large squares / heavy blur, 3 px for squares foreshortened to under 10 px across)
// around every pixel,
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
// 3. Ring checks around the refined point (three rings at 3/5, 1 and 7/5 of the radius; for radius
// 3 at 2, 3 and 4.2 px; sampled bilinearly in 1/256 px): exactly four sign changes on each (rejects
// edges, blobs, T- and L-junctions); two bright and two dark sectors, each pair alike, apart by a
// minimum contrast; the inner and outer rings repeating the ring (an X is constant along rays:
// rejects smooth blob saddles, the saddle-like gaps between letters and strokes); straight
// boundaries through the point (opposite crossings half a turn apart, the same directions on all
// three rings). Every ray from a corner stays in its square for at least the square's narrowest
// width (the smaller distance between opposite sides), so the outer ring plus the blur must fit in
// that width: radius 5 (outer ring 7 px) detects all from 8 px (rectangles) or 9 px (30-deg
// parallelograms) at blur sigma 0.7 and breaks below (0-30% at 7-8 px); radius 10 (14 px) needs ~22
// px. Radius 3 (grazing views: 60-75 deg between normal and line of sight squeeze a suit's squares
// to 6-12 px one way): the ring is the FAST-16 circle (radii 3..3.16, the 16 pixels of radius 5's
// inner ring); its inner and outer rings are not whole pixels but that circle's directions at 2
// and 4.2 px in 1/256 px, sampled bilinearly like the rest (3/5 of 3 = 1.8 px lies inside the
// blur of the centre's edges and lost sharp-angled corners in tests; 4.2 px plus the blur fits in
// 6 px squares; an outer ring at 5 px rejects more text but loses sharp-angled 6 px squares). Its
// symmetry window is at most 3 px (refine_radius_px 2..3: no wider than the ring; one of 4 reaches
// the next corners of 8 px squares, where a curved suit is no longer symmetric), so it is
// ~0.002-0.01 px less precise than radius 5 wherever radius 5 works; hence
// xcorner_ring_radius_for_square_px. Measured on synthetic 6-12 x 24 px squares (blur 0.7, noise
// 2): 96-100% detected, RMSE 0.018-0.029 px. It fires on no edge, T-, Y- or L-junction, disc or
// blob of the test clutter, but on a few gaps between letters of text (X-like at 3-5 px).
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
    // 5 (squares >= ~8-10 px across, blur sigma <= ~2 px), 10 (larger, blurrier) or 3 (squares
    // under 10 px across; refine_radius_px <= 3; see xcorner_params_for_ring_radius).
    int ring_radius_px = 5;
    // Peaks need response >= max(min_response, relative_threshold_permille / 1000 * strongest peak
    // of the image). Response units: 5 x ChESS R (see above); 40 per grey level of corner contrast.
    int32_t min_response = 600;
    int32_t relative_threshold_permille = 0;  // 0: absolute threshold only
    int nms_radius_px = 3;                    // a peak is the maximum of its (2n+1)^2 window
    // false: the response on every other row, and on the rows between only next to 16-pixel
    // blocks reaching a third of min_response (an eighth for ring radius 3, whose peaks are
    // narrower; about half the work); true: every pixel.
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
    int refine_radius_px = 4;              // symmetry window radius, 2..6 (ring 3: 2..3) [px]
    int32_t min_isotropy_permille = 60;    // 4 det/trace^2 of the gradient tensor (edges: 0)
    int32_t max_asymmetry_permille = 300;  // residual over energy of the symmetric fit
};

// Checks a parameter set (radius 3, 5 or 10, ranges). detect/refine return its error too.
Status validate_xcorner_params(const XCornerParams& params);

// base at ring radius 3, 5 or 10, with what that radius needs: for 3, refine_radius_px at most 3,
// nms_radius_px at most 2 (the response of a sharp-angled corner's neighbours can out-peak it in a
// 7 x 7 window) and 3/4 of base's min_response (blur takes more off a ring 3 px from the edges:
// at blur 1.4, contrast 80, 8-10 px squares: 82-95% detected become 96-100%); the rest as in base.
XCornerParams xcorner_params_for_ring_radius(int ring_radius_px,
                                             const XCornerParams& base = XCornerParams{});

// Squares narrower than this in the image use ring radius 3. Measured (test_xcorner_heavy,
// RingRadiusThreshold; rectangles and 30-deg-skewed parallelograms; blur 0.7 / contrast 190 and
// blur 1.4 / contrast 80): radius 5 detects >= 99.7% from 10 px up but only 95.0% at 9.1 px
// (poor) and 0-27% at 7-8 px; radius 3 is less precise than radius 5 wherever radius 5 works
// (0.0183 against 0.0166 px at 9 px) and detects less above 10 px under the poor conditions
// (98.8% against 99.7% at 10.2 px), more below (96.1% against 95.0% at 9.1 px).
inline constexpr float kXCornerSmallRingBelowPx = 10.0f;

// The ring radius for squares whose narrowest width in the image (the smaller distance between
// opposite sides; a rectangle's short side) is short_side_px: 3 below kXCornerSmallRingBelowPx,
// else 5 (also for NaN).
int xcorner_ring_radius_for_square_px(float short_side_px);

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
// integer peaks; peaks closer than max(refine_radius_px + 8, 9, 11 or 18 for ring radius 3, 5 or
// 10) to the border are not reported.
Status detect_xcorners(const cv::Mat& gray8, const XCornerParams& params, std::vector<XCorner>& out,
                       XCornerWorkspace& ws);
Status detect_xcorners(const cv::Mat& gray8, const XCornerParams& params,
                       std::vector<XCorner>& out);  // with a temporary workspace

// Local refinement for a tracker: for each prediction, the strongest ring response within +-2 px
// of the rounded prediction, where it is a local maximum inside that window and passes the checks;
// else the strongest within +-search_radius_px (a square window around the rounded prediction).
// It is checked and refined as in detection. out is resized to predicted_px.size(), one fix per
// prediction, in order. Near the image border the window reaches to ring_radius_px + 1 from it
// (the response ring on real pixels; beyond them the image is mirrored for the outer ring and the
// smoothing), and a corner must end up ring_radius_px inside: detection's margin is wider.
Status refine_xcorners(const cv::Mat& gray8, const std::vector<cv::Point2f>& predicted_px,
                       int search_radius_px, std::vector<XCornerFix>& out,
                       const XCornerParams& params = XCornerParams{});

// A prediction whose squares the image squeezes (a corner turning away): where it is, and the
// image vectors of one square of the lattice along u and along v there (from its neighbours).
struct XCornerAffinePrediction {
    cv::Point2f position_px;
    cv::Point2f square_u_px;
    cv::Point2f square_v_px;
};

// Refinement adapted to the local foreshortening: the neighbourhood of each prediction is
// resampled (bilinear, in 1/256 px, integer) so that the lattice's square there is
// canonical_square_px wide along both of its sides, searched within +-search_radius_px of that
// canonical grid and refined there as by refine_xcorners, and mapped back (position, the edge
// lines, the bright bisector and polarity in the image). Point symmetry survives the affine map,
// and at 60-75 deg the canonical X has four sectors as wide as the ring expects where the image's
// are 4-7 px across. Used only where the square is narrower than the canonical one along both
// sides (the map enlarges; it does not alias). A prediction with a degenerate or non-finite map,
// or outside the image, is not found (outside_image).
Status refine_xcorners_affine(const cv::Mat& gray8,
                              const std::vector<XCornerAffinePrediction>& predicted,
                              int canonical_square_px, int search_radius_px,
                              std::vector<XCornerFix>& out,
                              const XCornerParams& params = XCornerParams{});

// The dense response (CV_16SC1, same size; 0 within ring_radius_px + 1 of the border; ring radius
// 3, 5 or 10). For tests and pictures; detection does not build it.
Status xcorner_response_map(const cv::Mat& gray8, int ring_radius_px, cv::Mat& response16s);

// Binary angle to radians (for display; the integer is the exact value).
inline float binary_angle_rad(uint16_t a) {
    return static_cast<float>(a) * (6.28318530717958647692f / kBinaryAngleTurn);
}

}  // namespace skincap::core
