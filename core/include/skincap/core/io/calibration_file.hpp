// SPDX-License-Identifier: Apache-2.0
// calib.yml, the stereo calibration's file (OpenCV FileStorage YAML in the names of OpenCV's
// stereo_calib sample). Spec: docs/take-format.md.
#pragma once

#include <filesystem>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

// Reads calib.yml (OpenCV FileStorage YAML): image_width, image_height, M1, D1, M2, D2, R, T.
// Extra keys are ignored. Errors name the file and the key.
Result<StereoCalibration> read_calibration(const std::filesystem::path& file);

// Writes calib.yml in the same form (atomically: a temporary file renamed into place).
Status write_calibration(const std::filesystem::path& file, const StereoCalibration& calib);

}  // namespace skincap::core
