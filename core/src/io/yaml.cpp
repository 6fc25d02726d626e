// SPDX-License-Identifier: Apache-2.0
// OpenCV's FileStorage throws: everything is caught here and comes back as an Error naming the
// file.
#include "skincap/core/io/yaml.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <exception>

namespace skincap::core {

Error key_error(const std::string& file, const std::string& key, const std::string& what) {
    return make_error(Errc::parse_error, file + ": key '" + key + "' " + what);
}

std::string cv_error_text(const cv::Exception& e, int line_offset) {
    // OpenCV 4.6's YAML parser reports "(<line>): <what>" in `func` and its own function name in
    // `err` (the two are swapped in its CV_PARSE_ERROR_CPP); other errors have the text in `err`.
    const std::string_view func = e.func;
    if (e.code == cv::Error::StsParseError && func.size() > 1 && func[0] == '(') {
        const size_t close = func.find("): ");
        int line = 0;
        const auto [end, ec] = std::from_chars(func.data() + 1, func.data() + func.size(), line);
        if (close != std::string_view::npos && ec == std::errc() && end == func.data() + close) {
            return "line " + std::to_string(std::max(1, line - line_offset)) + ": " +
                   std::string(func.substr(close + 3));
        }
        return std::string(func);
    }
    return e.err;
}

namespace {

bool starts_with(std::string_view s, std::string_view prefix) {
    return s.substr(0, prefix.size()) == prefix;
}

// OpenCV 4.6's YAML parser loops forever on some multi-document inputs (found by fuzz_take: in
// persistence_yml.cpp, YAMLParser::parse() does not advance past a '-' that does not start "---"
// once the first document has ended, e.g. "---\n  a: 1\nb: -x\n"). The take's YAML files are one
// document whose top level is a block mapping starting at column 1, so everything else is refused
// here, before OpenCV sees it; then the top-level mapping can only end at the end of the text.
Status check_yaml_shape(std::string_view text, const std::string& file) {
    if (text.find('\0') != std::string_view::npos)
        return make_error(Errc::parse_error, file + ": contains a NUL byte (not a text file)");
    bool in_body = false, seen_doc_start = false;
    size_t line_no = 0;
    for (size_t pos = 0; pos < text.size();) {
        const size_t nl = text.find('\n', pos);
        std::string_view line = text.substr(pos, nl == std::string_view::npos ? nl : nl - pos);
        pos = nl == std::string_view::npos ? text.size() : nl + 1;
        ++line_no;
        const auto error = [&](const std::string& what) {
            return make_error(Errc::parse_error,
                              file + ": line " + std::to_string(line_no) + ": " + what);
        };
        if (in_body) {
            if (starts_with(line, "---") || starts_with(line, "..."))
                return error(
                    "only one YAML document is supported (no '---' or '...' after it starts)");
            continue;
        }
        const size_t first = line.find_first_not_of(" \t\r");
        if (first == std::string_view::npos || line[first] == '#' || line[0] == '%')
            continue;  // blank, comment, directive
        if (line.substr(0, line.find_last_not_of(" \t\r") + 1) == "---") {
            if (seen_doc_start)
                return error("only one YAML document is supported (a second '---')");
            seen_doc_start = true;
            continue;
        }
        const auto c = static_cast<unsigned char>(line[0]);
        if (!(std::isalnum(c) || c == '_'))
            return error("the top level must be a mapping, its keys starting in column 1");
        in_body = true;
    }
    if (!in_body)
        return make_error(Errc::parse_error, file + ": no top-level keys");
    return {};
}

}  // namespace

Status open_yaml(std::string_view text, const std::string& file, cv::FileStorage& storage) {
    if (text.substr(0, 3) == "\xEF\xBB\xBF")
        text.remove_prefix(3);
    if (text.find_first_not_of(" \t\r\n") == std::string_view::npos)
        return make_error(Errc::parse_error, file + ": empty file, expected YAML");
    if (Status s = check_yaml_shape(text, file); !s)
        return s;
    std::string buf;
    int added_lines = 0;
    if (text.substr(0, 5) != "%YAML") {
        buf = "%YAML:1.0\n";
        added_lines = 1;
    }
    buf.append(text);
    try {
        storage.open(
            buf, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error,
                          file + ": malformed YAML: " + cv_error_text(e, added_lines));
    } catch (const std::exception& e) {
        return make_error(Errc::parse_error, file + ": malformed YAML: " + e.what());
    }
    if (!storage.isOpened())
        return make_error(Errc::parse_error, file + ": cannot be parsed as YAML");
    return {};
}

Result<std::string> release_yaml(cv::FileStorage& storage, const std::string& file) {
    try {
        return storage.releaseAndGetString();
    } catch (const cv::Exception& e) {
        return make_error(Errc::internal, file + ": YAML writing failed: " + e.err);
    }
}

Result<cv::FileNode> yaml_key(const cv::FileStorage& storage, const std::string& file,
                              const std::string& key) {
    cv::FileNode node = storage[key];
    if (node.empty() || node.isNone())
        return make_error(Errc::not_found, file + ": key '" + key + "' is missing");
    return node;
}

Result<int64_t> yaml_int(const cv::FileNode& node, const std::string& file, const std::string& key,
                         int64_t min, int64_t max) {
    if (!node.isInt())
        return key_error(file, key, "must be an integer");
    const int64_t v = static_cast<int>(node);
    if (v < min || v > max) {
        return key_error(file, key,
                         "must be in " + std::to_string(min) + ".." + std::to_string(max) +
                             ", got " + std::to_string(v));
    }
    return v;
}

Result<double> yaml_real(const cv::FileNode& node, const std::string& file,
                         const std::string& key) {
    if (!node.isInt() && !node.isReal())
        return key_error(file, key, "must be a number");
    const double v =
        node.isInt() ? static_cast<double>(static_cast<int>(node)) : static_cast<double>(node);
    if (!std::isfinite(v))
        return key_error(file, key, "must be finite");
    return v;
}

}  // namespace skincap::core
