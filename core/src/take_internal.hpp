// Internals of the take format (docs/take-format.md) shared by take.cpp, calibration.cpp and the
// fuzz target: every parser of a take's text files works from memory, so the fuzzer reaches it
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

#include "skincap/core/calibration.hpp"
#include "skincap/core/ground_truth.hpp"
#include "skincap/core/result.hpp"
#include "skincap/core/take.hpp"

namespace skincap::core::detail {

// The version this code writes into take.yml and the newest it reads.
inline constexpr int kTakeVersion = 1;

inline constexpr std::string_view kFramesCsvHeader =
    "index,trigger_seq,trigger_ns,left_ts_ns,right_ts_ns,left_seq,right_seq,exposure_us";
inline constexpr std::string_view kGroundTruthCsvHeader = "u,v,x,y,z,vis_left,vis_right";

// Sanity limits on what a reader loads into memory (a hostile or corrupt take must fail cleanly,
// not exhaust memory): YAML files are a few hundred bytes, CSV files grow with the take.
inline constexpr size_t kMaxYamlBytes = size_t{1} << 20;         // 1 MiB
inline constexpr size_t kMaxCsvBytes = size_t{256} << 20;        // 256 MiB
inline constexpr size_t kMaxImageFileBytes = size_t{256} << 20;  // 256 MiB
inline constexpr int kMaxImageSide = 65535;                      // [px]

// frames.csv: rows must carry index 0, 1, 2, ... in order. The caller checks the row count
// against the frames present.
Result<std::vector<FrameMeta>> parse_frames_csv(std::string_view text, const std::string& file);
std::string format_frames_csv_row(const FrameMeta& meta);  // one line, '\n'-terminated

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
// "<file>: key '<key>' <what>", code parse_error.
Error key_error(const std::string& file, const std::string& key, const std::string& what);

// Whole-file I/O with errors naming the file: not_found if absent, parse_error if over max_bytes.
Result<std::string> read_file(const std::filesystem::path& file, size_t max_bytes);
Status write_file(const std::filesystem::path& file, std::string_view bytes);
// Writes FILE.tmp beside it and renames it over FILE, so readers see the old or the new file.
Status write_file_atomically(const std::filesystem::path& file, std::string_view bytes);

}  // namespace skincap::core::detail
