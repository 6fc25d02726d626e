// SPDX-License-Identifier: Apache-2.0
// libFuzzer target for the take format's parsers of outside input (docs/take-format.md): the same
// bytes go to the frames.csv and gt/NNNNNN.csv parsers, to the calib.yml, fabric.yml and take.yml
// parsers (OpenCV FileStorage from memory) and to the PGM frame check. Each must return a value or
// an Error naming the file, never crash, throw or leak; whatever parses must write back to text
// that parses to the same value, and a PGM the check accepts must decode (OpenCV) to exactly the
// 8-bit image its header describes.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#include <opencv2/imgcodecs.hpp>

#include "../../core/src/io/take_internal.hpp"

namespace {

using namespace skincap;
using namespace skincap::core;

void check(bool ok) {
    if (!ok)
        std::abort();  // libFuzzer reports it with the input
}

template <class T>
void check_names_file(const Result<T>& r, const std::string& file) {
    if (!r.ok())
        check(r.error().message.find(file) != std::string::npos);
}

bool same_meta(const PairMeta& a, const PairMeta& b) {
    return a.index == b.index && a.trigger_seq == b.trigger_seq && a.trigger_ns == b.trigger_ns &&
           a.left_ts_ns == b.left_ts_ns && a.right_ts_ns == b.right_ts_ns &&
           a.left_seq == b.left_seq && a.right_seq == b.right_seq && a.exposure_us == b.exposure_us;
}

bool same_corner(const GroundTruthCorner& a, const GroundTruthCorner& b) {
    // The writer keeps viewing angles to 0.01 degree; an unknown one (a seven-column file) it
    // writes as 180.
    auto same_angle = [](double x, double y) {
        return std::isfinite(x) ? std::fabs(x - y) <= 0.005 + 1e-9 : y == 180.0;
    };
    return a.u == b.u && a.v == b.v && a.pos_mm == b.pos_mm && a.vis_left == b.vis_left &&
           a.vis_right == b.vis_right && a.seen[0] == b.seen[0] && a.seen[1] == b.seen[1] &&
           same_angle(a.angle_deg[0], b.angle_deg[0]) && same_angle(a.angle_deg[1], b.angle_deg[1]);
}

void fuzz_frames_csv(std::string_view text) {
    const std::string file = "frames.csv";
    auto rows = detail::parse_frames_csv(text, file);
    check_names_file(rows, file);
    if (!rows)
        return;
    std::string again(detail::kFramesCsvHeader);
    again += '\n';
    for (const PairMeta& m : *rows)
        again += detail::format_frames_csv_row(m);
    auto back = detail::parse_frames_csv(again, file);
    check(back.ok() && back->size() == rows->size());
    for (size_t i = 0; i < rows->size(); ++i)
        check(same_meta((*rows)[i], (*back)[i]));
}

void fuzz_ground_truth_csv(std::string_view text) {
    const std::string file = "gt/000000.csv";
    auto corners = detail::parse_ground_truth_csv(text, file);
    check_names_file(corners, file);
    if (!corners)
        return;
    auto back = detail::parse_ground_truth_csv(detail::format_ground_truth_csv(*corners), file);
    check(back.ok() && back->size() == corners->size());
    for (size_t i = 0; i < corners->size(); ++i)
        check(same_corner((*corners)[i], (*back)[i]));
}

void fuzz_calibration(std::string_view text) {
    const std::string file = "calib.yml";
    auto calib = detail::parse_calibration_yaml(text, file);
    check_names_file(calib, file);
    if (!calib)
        return;
    auto yaml = detail::format_calibration_yaml(*calib, file);
    check(yaml.ok());
    auto back = detail::parse_calibration_yaml(*yaml, file);
    check(back.ok());
    check(back->image_size == calib->image_size && back->M1 == calib->M1 && back->M2 == calib->M2 &&
          back->R == calib->R && back->T_mm == calib->T_mm &&
          cv::norm(back->D1, calib->D1, cv::NORM_INF) == 0 &&
          cv::norm(back->D2, calib->D2, cv::NORM_INF) == 0);
}

void fuzz_fabric(std::string_view text) {
    const std::string file = "fabric.yml";
    auto fabric = detail::parse_fabric_yaml(text, file);
    check_names_file(fabric, file);
    if (!fabric)
        return;
    auto yaml = detail::format_fabric_yaml(*fabric, file);
    check(yaml.ok());
    auto back = detail::parse_fabric_yaml(*yaml, file);
    check(back.ok() && back->square_mm == fabric->square_mm);
}

void fuzz_take_yml(std::string_view text) {
    const std::string file = "take.yml";
    auto take = detail::parse_take_yaml(text, file);
    check_names_file(take, file);
    if (!take)
        return;
    check(take->version >= 1 && take->version <= detail::kTakeVersion);
    if (take->image_format) {
        auto yaml = detail::format_take_yaml(*take->image_format, file);
        check(yaml.ok());
        auto back = detail::parse_take_yaml(*yaml, file);
        check(back.ok() && back->image_format == take->image_format);
    }
}

void fuzz_pgm(std::string_view bytes) {
    const std::string file = "left/000000.pgm";
    auto header = detail::check_pgm(bytes, file);
    check_names_file(header, file);
    if (!header)
        return;
    const size_t pixels = size_t(header->width) * size_t(header->height);
    check(header->maxval == 255 && header->data_offset + pixels == bytes.size());
    std::string copy(bytes);
    cv::Mat img;
    try {
        img = cv::imdecode(cv::Mat(1, int(copy.size()), CV_8U, copy.data()), cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception&) {
        check(false);  // the check accepted what OpenCV cannot decode
    }
    check(img.type() == CV_8UC1 && img.cols == header->width && img.rows == header->height &&
          img.isContinuous());
    check(std::memcmp(img.data, copy.data() + header->data_offset, pixels) == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    fuzz_frames_csv(text);
    fuzz_ground_truth_csv(text);
    fuzz_calibration(text);
    fuzz_fabric(text);
    fuzz_take_yml(text);
    fuzz_pgm(text);
    return 0;
}
