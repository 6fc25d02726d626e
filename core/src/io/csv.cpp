// SPDX-License-Identifier: Apache-2.0
#include "csv.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <system_error>
#include <utility>

namespace skincap::core::detail {

namespace {

bool all_digits(std::string_view s) {
    if (s.empty())
        return false;
    for (char c : s) {
        if (c < '0' || c > '9')
            return false;
    }
    return true;
}

}  // namespace

std::string quote_excerpt(std::string_view s) {
    constexpr size_t kMaxChars = 40;
    std::string out = "'";
    for (size_t i = 0; i < s.size() && i < kMaxChars; ++i) {
        const auto c = static_cast<unsigned char>(s[i]);
        if (c >= 0x20 && c < 0x7f && c != '\'' && c != '\\') {
            out += static_cast<char>(c);
        } else {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\x%02x", c);
            out += buf;
        }
    }
    if (s.size() > kMaxChars)
        out += "...";
    out += "'";
    return out;
}

CsvReader::CsvReader(std::string_view text, std::string file, std::string_view header)
    : text_(text), file_(std::move(file)), header_(header) {
    size_t start = 0;
    while (true) {
        const size_t comma = header_.find(',', start);
        columns_.push_back(header_.substr(
            start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
        if (comma == std::string_view::npos)
            break;
        start = comma + 1;
    }
    fields_.reserve(columns_.size());
}

bool CsvReader::next_line(std::string_view& out) {
    if (pos_ >= text_.size())
        return false;
    const size_t nl = text_.find('\n', pos_);
    const size_t end = nl == std::string_view::npos ? text_.size() : nl;
    out = text_.substr(pos_, end - pos_);
    if (!out.empty() && out.back() == '\r')
        out.remove_suffix(1);
    pos_ = nl == std::string_view::npos ? text_.size() : nl + 1;
    ++line_;
    return true;
}

Error CsvReader::line_error(const std::string& what) const {
    return make_error(Errc::parse_error, file_ + ":" + std::to_string(line_) + ": " + what);
}

Error CsvReader::field_error(size_t col, const std::string& what) const {
    const std::string_view name = col < columns_.size() ? columns_[col] : std::string_view("?");
    return line_error("column " + std::to_string(col + 1) + " '" + std::string(name) +
                      "': " + what);
}

Status CsvReader::read_header() {
    std::string_view first;
    if (!next_line(first)) {
        line_ = 1;
        return line_error("empty file, expected the header '" + std::string(header_) + "'");
    }
    if (first != header_) {
        return line_error("header must be '" + std::string(header_) + "', got " +
                          quote_excerpt(first));
    }
    return {};
}

Result<bool> CsvReader::next_row() {
    std::string_view line;
    if (!next_line(line))
        return false;
    if (in_rows_) {
        ++row_;
    } else {
        in_rows_ = true;
        row_ = 0;
    }
    if (line.empty())
        return line_error("blank line (every line after the header is a row)");
    fields_.clear();
    size_t start = 0;
    while (true) {
        const size_t comma = line.find(',', start);
        if (comma == std::string_view::npos) {
            fields_.push_back(line.substr(start));
            break;
        }
        fields_.push_back(line.substr(start, comma - start));
        start = comma + 1;
        if (fields_.size() > columns_.size())
            break;  // already too many: no need to split a hostile line further
    }
    if (fields_.size() != columns_.size()) {
        const std::string got = fields_.size() > columns_.size()
                                    ? "more than " + std::to_string(columns_.size())
                                    : std::to_string(fields_.size());
        return line_error(got + " fields, expected " + std::to_string(columns_.size()) + " (" +
                          std::string(header_) + ")");
    }
    return true;
}

Result<uint64_t> CsvReader::unsigned_field(size_t col, uint64_t max) const {
    const std::string_view s = fields_.at(col);
    if (!all_digits(s))
        return field_error(col, quote_excerpt(s) + " is not an unsigned integer");
    uint64_t v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || v > max)
        return field_error(col, quote_excerpt(s) + " is out of range 0.." + std::to_string(max));
    return v;
}

Result<int64_t> CsvReader::signed_field(size_t col, int64_t min, int64_t max) const {
    const std::string_view s = fields_.at(col);
    const std::string_view digits = !s.empty() && s[0] == '-' ? s.substr(1) : s;
    if (!all_digits(digits))
        return field_error(col, quote_excerpt(s) + " is not an integer");
    int64_t v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || v < min || v > max) {
        return field_error(col, quote_excerpt(s) + " is out of range " + std::to_string(min) +
                                    ".." + std::to_string(max));
    }
    return v;
}

Result<double> CsvReader::real_field(size_t col) const {
    const std::string_view s = fields_.at(col);
    double v = 0;
    // from_chars never skips whitespace or accepts '+'; it does accept "inf" and "nan", which the
    // finiteness check below turns away.
    const auto [end, ec] =
        std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::general);
    if (s.empty() || ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v))
        return field_error(col, quote_excerpt(s) + " is not a finite decimal number");
    return v;
}

Result<bool> CsvReader::flag_field(size_t col) const {
    const std::string_view s = fields_.at(col);
    if (s == "0")
        return false;
    if (s == "1")
        return true;
    return field_error(col, quote_excerpt(s) + " must be 0 or 1");
}

}  // namespace skincap::core::detail
