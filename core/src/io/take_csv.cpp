// SPDX-License-Identifier: Apache-2.0
// The take's two CSV schemas, frames.csv and gt/NNNNNN.csv (docs/take-format.md), on csv.hpp.
#include <charconv>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>

#include "csv.hpp"
#include "take_internal.hpp"

namespace skincap::core::detail {

namespace {

template <class T, class V>
Status assign(T& dst, Result<V> field) {
    if (!field)
        return field.error();
    dst = static_cast<T>(*field);
    return {};
}

void append_double(std::string& out, double v) {
    // Shortest text that reads back to the same double (std::from_chars in the reader).
    char buf[32];
    const auto res = std::to_chars(buf, buf + sizeof buf, v);
    out.append(buf, res.ptr);
}

// The leftmost bad field's error (a braced list is evaluated left to right).
Status first_error(std::initializer_list<Status> fields) {
    for (const Status& s : fields)
        if (!s)
            return s;
    return {};
}

// Every row of a CSV text with this header, each read into a T by row(csv, out); the first bad
// row ends it with that row's error.
template <class T, class Row>
Result<std::vector<T>> read_rows(std::string_view text, const std::string& file,
                                 std::string_view header, Row row) {
    CsvReader csv(text, file, header);
    if (Status s = csv.read_header(); !s)
        return s.error();
    std::vector<T> rows;
    while (true) {
        Result<bool> more = csv.next_row();
        if (!more)
            return more.error();
        if (!*more)
            break;
        T r;
        if (Status s = row(csv, r); !s)
            return s.error();
        rows.push_back(r);
    }
    return rows;
}

}  // namespace

Result<std::vector<PairMeta>> parse_frames_csv(std::string_view text, const std::string& file) {
    return read_rows<PairMeta>(text, file, kFramesCsvHeader, [](CsvReader& csv, PairMeta& m) {
        if (Status s = first_error({
                assign(m.index, csv.unsigned_field(0)),
                assign(m.trigger_seq, csv.unsigned_field(1)),
                assign(m.trigger_ns, csv.signed_field(2)),
                assign(m.left_ts_ns, csv.signed_field(3)),
                assign(m.right_ts_ns, csv.signed_field(4)),
                assign(m.left_seq, csv.unsigned_field(5)),
                assign(m.right_seq, csv.unsigned_field(6)),
                assign(m.exposure_us, csv.unsigned_field(7, std::numeric_limits<uint32_t>::max())),
            });
            !s)
            return s;
        if (m.index != csv.row()) {
            return Status(csv.field_error(0, std::to_string(m.index) +
                                                 " does not match the row order (row k is frame "
                                                 "k), expected " +
                                                 std::to_string(csv.row())));
        }
        return Status();
    });
}

std::string format_frames_csv_row(const PairMeta& m) {
    std::string out;
    for (const std::string& f :
         {std::to_string(m.index), std::to_string(m.trigger_seq), std::to_string(m.trigger_ns),
          std::to_string(m.left_ts_ns), std::to_string(m.right_ts_ns), std::to_string(m.left_seq),
          std::to_string(m.right_seq), std::to_string(m.exposure_us)}) {
        if (!out.empty())
            out += ',';
        out += f;
    }
    out += '\n';
    return out;
}

Result<std::vector<GroundTruthCorner>> parse_ground_truth_csv(std::string_view text,
                                                              const std::string& file) {
    constexpr int64_t kIntMin = std::numeric_limits<int>::min();
    constexpr int64_t kIntMax = std::numeric_limits<int>::max();
    auto common = [](CsvReader& csv, GroundTruthCorner& c) {
        return first_error({
            assign(c.u, csv.signed_field(0, kIntMin, kIntMax)),
            assign(c.v, csv.signed_field(1, kIntMin, kIntMax)),
            assign(c.pos_mm.x, csv.real_field(2)),
            assign(c.pos_mm.y, csv.real_field(3)),
            assign(c.pos_mm.z, csv.real_field(4)),
            assign(c.vis_left, csv.flag_field(5)),
            assign(c.vis_right, csv.flag_field(6)),
        });
    };
    // Takes written before the viewing angles (seven columns): seen as the detector-visibility.
    std::string_view first_line = text.substr(0, text.find('\n'));
    if (!first_line.empty() && first_line.back() == '\r')
        first_line.remove_suffix(1);
    if (first_line == kGroundTruthCsvHeaderV1) {
        return read_rows<GroundTruthCorner>(text, file, kGroundTruthCsvHeaderV1,
                                            [&](CsvReader& csv, GroundTruthCorner& c) {
                                                Status s = common(csv, c);
                                                c.seen[0] = c.vis_left;
                                                c.seen[1] = c.vis_right;
                                                return s;
                                            });
    }
    auto rows = read_rows<GroundTruthCorner>(
        text, file, kGroundTruthCsvHeader, [&](CsvReader& csv, GroundTruthCorner& c) {
            Status s = common(csv, c);
            if (!s)
                return s;
            for (int v = 0; v < 2; ++v) {
                auto a = csv.real_field(size_t(7 + v));
                if (!a)
                    return Status(a.error());
                if (!(*a >= 0.0 && *a <= 180.0))
                    return Status(
                        csv.field_error(size_t(7 + v), "viewing angle must be in [0, 180] deg"));
                c.angle_deg[v] = *a;
            }
            return first_error(
                {assign(c.seen[0], csv.flag_field(9)), assign(c.seen[1], csv.flag_field(10))});
        });
    if (!rows) {
        // Name both headers a reader takes.
        const std::string want = "header must be '" + std::string(kGroundTruthCsvHeader) + "'";
        Error e = rows.error();
        if (const size_t at = e.message.find(want); at != std::string::npos) {
            e.message.insert(at + want.size(),
                             " (or, in a take written before the viewing angles, '" +
                                 std::string(kGroundTruthCsvHeaderV1) + "')");
            return e;
        }
    }
    return rows;
}

std::string format_ground_truth_csv(const std::vector<GroundTruthCorner>& corners) {
    std::string out(kGroundTruthCsvHeader);
    out += '\n';
    out.reserve(out.size() + corners.size() * 64);
    for (const GroundTruthCorner& c : corners) {
        out += std::to_string(c.u);
        out += ',';
        out += std::to_string(c.v);
        for (double p : {c.pos_mm.x, c.pos_mm.y, c.pos_mm.z}) {
            out += ',';
            append_double(out, p);
        }
        out += c.vis_left ? ",1" : ",0";
        out += c.vis_right ? ",1" : ",0";
        for (double a : c.angle_deg) {
            out += ',';
            // Rounded to 0.01 deg (enough for binning; keeps the files small). Unknown (a take
            // from before the angles, rewritten): 180, facing away.
            append_double(out, std::isfinite(a) ? std::round(a * 100.0) / 100.0 : 180.0);
        }
        out += c.seen[0] ? ",1" : ",0";
        out += c.seen[1] ? ",1\n" : ",0\n";
    }
    return out;
}

}  // namespace skincap::core::detail
