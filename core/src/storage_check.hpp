// Shape checks of the arrays read back from skincap's OpenCV FileStorage files (rest model,
// tracker state): an error names the file and the key, and no half-read array is used.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "skincap/core/result.hpp"

namespace skincap::core::detail {

// An N x 2 integer grid with N >= 1 (the lattice's grid coordinates).
inline Status check_grid(const cv::Mat& uv, const std::string& file, const char* key) {
    if (uv.rows < 1 || uv.cols != 2 || uv.type() != CV_32S)
        return make_error(Errc::parse_error,
                          file + ": key '" + std::string(key) + "' must be Nx2 integers");
    return {};
}

// rows x cols of the given type (one row per vertex).
inline Status check_shape(const cv::Mat& m, int rows, int cols, int type, const std::string& file,
                          const char* key) {
    if (m.rows != rows || m.cols != cols || m.type() != type)
        return make_error(Errc::parse_error, file + ": key '" + std::string(key) + "' must be " +
                                                 std::to_string(rows) + "x" + std::to_string(cols));
    return {};
}

}  // namespace skincap::core::detail
