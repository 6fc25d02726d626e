// SPDX-License-Identifier: Apache-2.0
// Stereo calibration of the rig from chessboard image pairs (`skincap calibrate`): OpenCV's
// chessboard detector and calibration, each camera first, then the stereo extrinsics. Pure: images
// in, calibration and report out; no threads, no clocks, errors as values.
#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

enum class CornerDetector {
    // cv::findChessboardCorners (ADAPTIVE_THRESH | NORMALIZE_IMAGE) refined by cv::cornerSubPix
    // over an 11x11 window.
    classic,
    // cv::findChessboardCornersSB (NORMALIZE_IMAGE | EXHAUSTIVE | ACCURACY).
    sector_based,
};

struct StereoCalibrationOptions {
    CornerDetector detector = CornerDetector::classic;
    // true: cv::stereoCalibrate with CALIB_USE_INTRINSIC_GUESS, the per-camera intrinsics refined
    // jointly with R, T; false: CALIB_FIX_INTRINSIC, R, T only. On the OpenCV sample pairs the
    // joint refinement is slightly better also on held-out pairs (leave-one-out RMS 0.224 vs 0.226
    // px).
    bool refine_intrinsics = true;
    std::size_t min_pairs = 3;  // fewer usable pairs is an error
};

// One stereo view of the board; names (file names) are only for messages and the report.
struct StereoImagePair {
    std::string left_name, right_name;
    cv::Mat left, right;  // 8-bit, 1 or 3 channels
};

// The board corners found in one pair: row by row, board.width per row, as OpenCV orders them.
struct PairCorners {
    std::string left_name, right_name;
    cv::Size left_size_px, right_size_px;
    bool found_left = false, found_right = false;
    std::vector<cv::Point2f> left_px, right_px;  // empty where not found

    bool found() const { return found_left && found_right; }
};

struct PairReport {
    std::size_t index = 0;  // position in the input list
    std::string left_name, right_name;
    // RMS over the pair's 2 * board.area() points of both views [px]: the board pose is
    // re-estimated for this pair alone (left camera, both views' residuals minimised together with
    // the final M1, D1, M2, D2, R, T fixed) and the board points projected into each view.
    double rms_px = 0.0;
};

struct RejectedPair {
    std::size_t index = 0;
    std::string left_name, right_name;
    std::string reason;  // e.g. "board not found in right10.jpg"
};

struct StereoCalibrationReport {
    double stereo_rms_px = 0.0;  // cv::stereoCalibrate's RMS over all used points of both views
    double left_rms_px = 0.0;    // cv::calibrateCamera's RMS of each camera alone (before stereo)
    double right_rms_px = 0.0;
    std::vector<PairReport> pairs;  // the pairs used, in input order
    std::vector<RejectedPair> rejected;
};

struct StereoCalibrationResult {
    StereoCalibration calib;  // T_mm in the unit of square_mm
    StereoCalibrationReport report;
};

// Reads both images as 8-bit grayscale; names are the file names. Errors name the file.
Result<StereoImagePair> load_image_pair(const std::filesystem::path& left,
                                        const std::filesystem::path& right);

// Finds the board (board = inner corners, width x height) in both views of one pair. A view where
// the board is missing is not an error (found_left / found_right say); an empty or non-8-bit image
// is.
Result<PairCorners> find_pair_corners(const StereoImagePair& pair, cv::Size board,
                                      const StereoCalibrationOptions& options = {});

// Calibrates from detected corners: pairs missing the board in either view are rejected (listed
// in the report); all images must share one size; at least options.min_pairs must remain.
Result<StereoCalibrationResult> calibrate_stereo_from_corners(
    const std::vector<PairCorners>& pairs, cv::Size board, double square_mm,
    const StereoCalibrationOptions& options = {});

// Detection then calibration. on_pair, if set, is called after each pair's detection (progress).
Result<StereoCalibrationResult> calibrate_stereo(
    const std::vector<StereoImagePair>& pairs, cv::Size board, double square_mm,
    const StereoCalibrationOptions& options = {},
    const std::function<void(std::size_t index, const PairCorners&)>& on_pair = {});

// One pair's reprojection RMS under a given calibration [px], as PairReport::rms_px defines it;
// e.g. to check a calibration against pairs it was not computed from.
Result<double> stereo_pair_rms_px(const StereoCalibration& calib, const PairCorners& pair,
                                  cv::Size board, double square_mm);

}  // namespace skincap::core
