// SPDX-License-Identifier: Apache-2.0
// skincap's per-vertex OpenCV FileStorage files (rest model, tracker state): written whole and
// atomically; read with every key checked, the grid and each array for shape and type, an error
// naming the file and the key, so no half-read array is used.
#pragma once

#include <filesystem>
#include <functional>
#include <initializer_list>
#include <string>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core::detail {

// Writes what `fill` puts into a FileStorage (YAML) to file, atomically (io/file.hpp).
Status save_storage(const std::filesystem::path& file,
                    const std::function<void(cv::FileStorage&)>& fill);
// Opens file for reading into fs: not_found if it is not a file; parse_error naming the first of
// `keys` that is missing.
Status open_storage(const std::filesystem::path& file, std::initializer_list<const char*> keys,
                    cv::FileStorage& fs);

struct VertexArray {
    const char* key;
    cv::Mat* out;
    int cols, type;  // one row per vertex
};

// The N x 2 integer grid under grid_key (N >= 1), then each array, N rows of its cols and type.
inline Status read_vertex_arrays(const cv::FileStorage& fs, const std::string& file,
                                 const char* grid_key, cv::Mat& uv,
                                 std::initializer_list<VertexArray> arrays) {
    fs[grid_key] >> uv;
    if (uv.rows < 1 || uv.cols != 2 || uv.type() != CV_32S)
        return make_error(Errc::parse_error,
                          file + ": key '" + std::string(grid_key) + "' must be Nx2 integers");
    for (const auto& a : arrays) {
        fs[a.key] >> *a.out;
        if (a.out->rows != uv.rows || a.out->cols != a.cols || a.out->type() != a.type)
            return make_error(Errc::parse_error, file + ": key '" + std::string(a.key) +
                                                     "' must be " + std::to_string(uv.rows) + "x" +
                                                     std::to_string(a.cols));
    }
    return {};
}

}  // namespace skincap::core::detail
