// SPDX-License-Identifier: Apache-2.0
// Strict reader for the take's two CSV schemas, frames.csv and gt/NNNNNN.csv (docs/take-format.md).
//
// Hand-written on purpose: both schemas are fixed and tiny (a known header line, integer or decimal
// fields, no quoting, no blanks), and a bad take must fail with the exact file, line and column of
// the offending field. A general CSV library would accept more than the spec allows (quotes,
// whitespace, ragged rows) and would not give line/column-exact errors for free.
//
// Accepted: LF or CRLF line ends; the last line's end is optional. Not accepted: blank lines,
// spaces around fields, quotes, a byte-order mark, '+' signs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "skincap/core/base/result.hpp"

namespace skincap::core::detail {

class CsvReader {
  public:
    // `file` names the input in every error; `header` is the exact first line.
    CsvReader(std::string_view text, std::string file, std::string_view header);

    // Checks the first line against the header.
    Status read_header();
    // Moves to the next data row: true if there is one, false at the end of the text, an error for
    // a blank line or a row with the wrong number of fields.
    Result<bool> next_row();

    size_t line() const { return line_; }  // 1-based line number of the current row
    size_t row() const { return row_; }    // 0-based index of the current data row

    // Field parsers for the current row; `col` is 0-based, errors print it 1-based with its name.
    // Integers are [-]digits only, in [min, max]; reals are finite decimals (std::from_chars
    // general format); flags are 0 or 1.
    Result<uint64_t> unsigned_field(size_t col,
                                    uint64_t max = std::numeric_limits<uint64_t>::max()) const;
    Result<int64_t> signed_field(size_t col, int64_t min = std::numeric_limits<int64_t>::min(),
                                 int64_t max = std::numeric_limits<int64_t>::max()) const;
    Result<double> real_field(size_t col) const;
    Result<bool> flag_field(size_t col) const;

    // "<file>:<line>: column <n> '<name>': <what>"
    Error field_error(size_t col, const std::string& what) const;
    // "<file>:<line>: <what>"
    Error line_error(const std::string& what) const;

  private:
    bool next_line(std::string_view& out);

    std::string_view text_;
    std::string file_;
    std::string_view header_;
    std::vector<std::string_view> columns_;  // names, split from the header
    std::vector<std::string_view> fields_;   // of the current row
    size_t pos_ = 0;
    size_t line_ = 0;
    size_t row_ = 0;
    bool in_rows_ = false;
};

// A bounded, printable excerpt of outside input for an error message: at most 40 characters,
// control and non-ASCII bytes as \xNN, in single quotes.
std::string quote_excerpt(std::string_view s);

}  // namespace skincap::core::detail
