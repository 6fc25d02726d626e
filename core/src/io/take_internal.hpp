// SPDX-License-Identifier: Apache-2.0
// Internals of the take format (docs/take-format.md) shared by take.cpp, calibration_file.cpp and
// the fuzz target: every parser of a take's text files works from memory, so the fuzzer reaches it
// without touching the disk, and the file readers only add the reading.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/ground_truth.hpp"
#include "skincap/core/base/result.hpp"
#include "skincap/core/io/file.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/core/io/yaml.hpp"

namespace skincap::core::detail {

// The version this code writes into take.yml and the newest it reads.
inline constexpr int kTakeVersion = 1;

inline constexpr std::string_view kFramesCsvHeader =
    "index,trigger_seq,trigger_ns,left_ts_ns,right_ts_ns,left_seq,right_seq,exposure_us";
// Version-1 takes' ground truth; the writer adds the viewing angles and the geometric visibility.
inline constexpr std::string_view kGroundTruthCsvHeaderV1 = "u,v,x,y,z,vis_left,vis_right";
inline constexpr std::string_view kGroundTruthCsvHeader =
    "u,v,x,y,z,vis_left,vis_right,angle_left_deg,angle_right_deg,seen_left,seen_right";

// Sanity limits on what a reader loads into memory (a hostile or corrupt take must fail cleanly,
// not exhaust memory; YAML files: kMaxYamlBytes in io/yaml.hpp): CSV files grow with the take.
inline constexpr size_t kMaxCsvBytes = size_t{256} << 20;        // 256 MiB
inline constexpr size_t kMaxImageFileBytes = size_t{256} << 20;  // 256 MiB
inline constexpr int kMaxImageSide = 65535;                      // [px]

// frames.csv: rows must carry index 0, 1, 2, ... in order. The caller checks the row count
// against the frames present.
Result<std::vector<PairMeta>> parse_frames_csv(std::string_view text, const std::string& file);
std::string format_frames_csv_row(const PairMeta& meta);  // one line, '\n'-terminated

// gt/NNNNNN.csv. Positions print in the shortest form that reads back to the same double.
Result<std::vector<GroundTruthCorner>> parse_ground_truth_csv(std::string_view text,
                                                              const std::string& file);
std::string format_ground_truth_csv(const std::vector<GroundTruthCorner>& corners);

// calib.yml from memory; `file` names it in errors.
Result<StereoCalibration> parse_calibration_yaml(std::string_view text, const std::string& file);
Result<std::string> format_calibration_yaml(const StereoCalibration& calib,
                                            const std::string& file);
// The checks parse_calibration_yaml applies, on a calibration in memory (the writers use it so
// that nothing a reader would refuse gets written).
Status validate_calibration(const StereoCalibration& calib, const std::string& file);

// fabric.yml and take.yml from memory.
Result<FabricInfo> parse_fabric_yaml(std::string_view text, const std::string& file);
Result<std::string> format_fabric_yaml(const FabricInfo& fabric, const std::string& file);
struct TakeYaml {
    int version = 1;                          // skincap_take_version
    std::optional<ImageFormat> image_format;  // image_format, if the file states it
};
Result<TakeYaml> parse_take_yaml(std::string_view text, const std::string& file);
Result<std::string> format_take_yaml(ImageFormat format, const std::string& file);
// "png" or "pgm", as take.yml spells it (and the frames' extension without the dot).
const char* image_format_name(ImageFormat format);

// A frame file in PGM: binary netpbm (P5), maxval 255, exactly width * height bytes of pixels
// after the header. Checked here rather than left to OpenCV, which reads maxval 100 unscaled as
// 8-bit and prints to stderr on truncated data.
struct PgmHeader {
    int width = 0, height = 0;
    int maxval = 0;
    size_t data_offset = 0;  // where the pixels start
};
Result<PgmHeader> check_pgm(std::string_view bytes, const std::string& file);

}  // namespace skincap::core::detail
