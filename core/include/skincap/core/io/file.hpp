// SPDX-License-Identifier: Apache-2.0
// Whole files with errors as values, and the one atomic writer every file writer of skincap uses
// (take, calibration, rest model, tracker state, PLY, exports, summaries).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

// Whole-file I/O with errors naming the file: not_found if absent, parse_error if over max_bytes.
Result<std::string> read_file(const std::filesystem::path& file, size_t max_bytes);
Status write_file(const std::filesystem::path& file, std::string_view bytes);
// Writes FILE.tmp beside it and renames it over FILE, so readers see the old or the new file.
Status write_file_atomically(const std::filesystem::path& file, std::string_view bytes);

}  // namespace skincap::core
