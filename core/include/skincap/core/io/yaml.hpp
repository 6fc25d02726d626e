// SPDX-License-Identifier: Apache-2.0
// YAML through OpenCV's FileStorage with errors as values: every parser of skincap's YAML files
// (take, calibration, rig, export) opens and reads keys through these, so an error names the file,
// the key and the line, and nothing throws.
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>
#include <string_view>
#include <utility>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

// A reader refuses YAML files larger than this (skincap's are a few hundred bytes; a hostile or
// corrupt file must fail cleanly, not exhaust memory).
inline constexpr size_t kMaxYamlBytes = size_t{1} << 20;  // 1 MiB

// Opens YAML text with cv::FileStorage, converting its exceptions to an Error naming `file`.
// A missing "%YAML" first line is supplied (hand-written files rarely have it; OpenCV needs it to
// pick its YAML parser); a UTF-8 byte-order mark is skipped.
Status open_yaml(std::string_view text, const std::string& file, cv::FileStorage& fs);
// The message of an OpenCV exception, without OpenCV's source location; for YAML parse errors
// "line N: what", N counted in the original text (`line_offset` lines were prepended to it).
std::string cv_error_text(const cv::Exception& e, int line_offset = 0);
// Text of a cv::FileStorage opened for writing YAML to memory; errors name `file`.
Result<std::string> release_yaml(cv::FileStorage& fs, const std::string& file);
// The node of a top-level key: not_found "<file>: key '<key>' is missing" if absent.
Result<cv::FileNode> yaml_key(const cv::FileStorage& fs, const std::string& file,
                              const std::string& key);
// A YAML integer (no fraction) in [min, max], or a finite number (integer or real).
Result<int64_t> yaml_int(const cv::FileNode& node, const std::string& file, const std::string& key,
                         int64_t min, int64_t max);
Result<double> yaml_real(const cv::FileNode& node, const std::string& file, const std::string& key);
// Opens text as YAML and returns parse(storage), a Result: OpenCV's exceptions come back as a
// parse_error naming the file (and the line), any other exception as an internal error.
template <class Parse>
auto parse_yaml(std::string_view text, const std::string& file, Parse&& parse)
    -> decltype(parse(std::declval<cv::FileStorage&>())) {
    try {
        cv::FileStorage storage;
        if (Status s = open_yaml(text, file, storage); !s)
            return s.error();
        return parse(storage);
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, file + ": " + cv_error_text(e));
    } catch (const std::exception& e) {
        return make_error(Errc::internal, file + ": " + e.what());
    }
}

// "<file>: key '<key>' <what>", code parse_error.
Error key_error(const std::string& file, const std::string& key, const std::string& what);

}  // namespace skincap::core
