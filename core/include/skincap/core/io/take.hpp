// SPDX-License-Identifier: Apache-2.0
// The take: a folder of synchronised stereo frames with their calibration, written by the simulator
// and by the box, read by every offline tool. The one spec is docs/take-format.md; change both
// together.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/ground_truth.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

struct FabricInfo {
    double square_mm = 20.0;  // checker square size at rest [mm]
    // Squares around a sleeve whose grid closes on itself (its seam: the fabric's grid continues
    // across it, one grid axis wraps with this period); 0: an open fabric. 0 or >= 3.
    int around_squares = 0;
};

// Per-frame metadata (frames.csv). Optional in a take: without it, only `index` is known.
struct PairMeta {
    uint64_t index = 0;        // pair index = file number
    uint64_t trigger_seq = 0;  // trigger pulse sequence number
    int64_t trigger_ns = 0;    // trigger edge [ns, box clock]
    int64_t left_ts_ns =
        0;  // sensor timestamp of the left frame, start of exposure [ns, box clock]
    int64_t right_ts_ns = 0;
    uint64_t left_seq = 0;  // camera frame sequence numbers
    uint64_t right_seq = 0;
    uint32_t exposure_us = 0;
};

struct TakeFrame {
    PairMeta meta;
    cv::Mat left, right;  // CV_8UC1, calibration's image size
};

// The file format of a take's frames; all frames of a take have the same one.
//   png: left/NNNNNN.png, zlib level 1 (~40 ms per 1456x1088 image here: not at camera rate).
//   pgm: left/NNNNNN.pgm, binary netpbm P5, 8-bit, uncompressed (~0.1 ms per image, ~1.6 MB).
enum class ImageFormat { png, pgm };

struct TakeWriterOptions {
    ImageFormat format = ImageFormat::png;
};

// Writes a take into DIR.partial/ and renames it to DIR on finish(), so a take that was cut short
// is never mistaken for a whole one.
class TakeWriter {
  public:
    static Result<std::unique_ptr<TakeWriter>> create(const std::filesystem::path& dir,
                                                      const StereoCalibration& calib,
                                                      const FabricInfo& fabric,
                                                      const TakeWriterOptions& options = {});
    ~TakeWriter();
    TakeWriter(const TakeWriter&) = delete;
    TakeWriter& operator=(const TakeWriter&) = delete;

    // Frames must arrive in index order 0, 1, 2, ...; gt may be null (no ground truth).
    Status write_frame(const PairMeta& meta, const cv::Mat& left, const cv::Mat& right,
                       const std::vector<GroundTruthCorner>* gt = nullptr);
    Status finish();
    uint64_t frames_written() const;

  private:
    struct Impl;
    explicit TakeWriter(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

class TakeReader {
  public:
    // Validates the whole folder up front (calib.yml, fabric.yml, frame files present, of one
    // format and numbered without gaps, metadata rows); errors name the file and the field.
    static Result<std::unique_ptr<TakeReader>> open(const std::filesystem::path& dir);
    ~TakeReader();
    TakeReader(const TakeReader&) = delete;
    TakeReader& operator=(const TakeReader&) = delete;

    const std::filesystem::path& dir() const;
    const StereoCalibration& calibration() const;
    const FabricInfo& fabric() const;
    size_t frame_count() const;
    bool has_metadata() const;
    bool has_ground_truth() const;
    // The frames' format, from the files present (take.yml's image_format when there are none).
    ImageFormat image_format() const;
    const PairMeta& meta(size_t index) const;

    // Reads and checks one pair (readable, 8-bit grayscale, size as calib.yml states).
    Result<TakeFrame> read_frame(size_t index) const;
    Result<std::vector<GroundTruthCorner>> read_ground_truth(size_t index) const;

  private:
    struct Impl;
    explicit TakeReader(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace skincap::core
