// The take folder: TakeWriter and TakeReader. The one spec is docs/take-format.md; change both
// together.
#include "skincap/core/take.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <string_view>
#include <system_error>

#include "take_internal.hpp"

namespace skincap::core {

namespace fs = std::filesystem;

namespace {

constexpr std::string_view kPng = ".png";
constexpr std::string_view kCsv = ".csv";

Error internal_error(const std::string& where, const std::exception& e) {
    return make_error(Errc::internal, where + ": " + e.what());
}

}  // namespace

namespace detail {

Result<FabricInfo> parse_fabric_yaml(std::string_view text, const std::string& file) {
    try {
        cv::FileStorage storage;
        if (Status s = open_yaml(text, file, storage); !s)
            return s.error();
        Result<cv::FileNode> node = yaml_key(storage, file, "square_mm");
        if (!node)
            return node.error();
        Result<double> v = yaml_real(*node, file, "square_mm");
        if (!v)
            return v.error();
        if (!(*v > 0))
            return key_error(file, "square_mm", "must be > 0, got " + std::to_string(*v));
        FabricInfo fabric;
        fabric.square_mm = *v;
        return fabric;
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, file + ": " + detail::cv_error_text(e));
    } catch (const std::exception& e) {
        return internal_error(file, e);
    }
}

Result<std::string> format_fabric_yaml(const FabricInfo& fabric, const std::string& file) {
    if (!(fabric.square_mm > 0) || !std::isfinite(fabric.square_mm)) {
        return make_error(Errc::invalid_argument,
                          file + ": key 'square_mm' must be finite and > 0, got " +
                              std::to_string(fabric.square_mm));
    }
    try {
        cv::FileStorage storage(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                            cv::FileStorage::FORMAT_YAML);
        storage.writeComment("skincap fabric (docs/take-format.md): checker square at rest [mm]");
        storage << "square_mm" << fabric.square_mm;
        return release_yaml(storage, file);
    } catch (const cv::Exception& e) {
        return make_error(Errc::internal,
                          file + ": YAML writing failed: " + detail::cv_error_text(e));
    }
}

Result<int> parse_take_yaml(std::string_view text, const std::string& file) {
    try {
        cv::FileStorage storage;
        if (Status s = open_yaml(text, file, storage); !s)
            return s.error();
        Result<cv::FileNode> node = yaml_key(storage, file, "skincap_take_version");
        if (!node)
            return node.error();
        Result<int64_t> v =
            yaml_int(*node, file, "skincap_take_version", 1, std::numeric_limits<int>::max());
        if (!v)
            return v.error();
        if (*v > kTakeVersion) {
            return make_error(Errc::not_supported, file + ": key 'skincap_take_version' is " +
                                                       std::to_string(*v) +
                                                       ", newer than this reader (" +
                                                       std::to_string(kTakeVersion) + ")");
        }
        return static_cast<int>(*v);
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, file + ": " + detail::cv_error_text(e));
    } catch (const std::exception& e) {
        return internal_error(file, e);
    }
}

Result<std::string> format_take_yaml(const std::string& file) {
    try {
        cv::FileStorage storage(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                            cv::FileStorage::FORMAT_YAML);
        storage.writeComment("skincap take (docs/take-format.md)");
        storage << "skincap_take_version" << kTakeVersion;
        return release_yaml(storage, file);
    } catch (const cv::Exception& e) {
        return make_error(Errc::internal,
                          file + ": YAML writing failed: " + detail::cv_error_text(e));
    }
}

}  // namespace detail

namespace {

// NNNNNN<ext>: the pair index, zero-padded to 6 digits, more digits past 999999.
std::string frame_file_name(uint64_t index, std::string_view ext) {
    std::string digits = std::to_string(index);
    if (digits.size() < 6)
        digits.insert(0, 6 - digits.size(), '0');
    return digits + std::string(ext);
}

// The index of a frame file name, if `name` is exactly frame_file_name(index, ".png").
bool parse_frame_file_name(std::string_view name, uint64_t& index) {
    if (name.size() <= kPng.size() || name.substr(name.size() - kPng.size()) != kPng)
        return false;
    const std::string_view stem = name.substr(0, name.size() - kPng.size());
    if (stem.size() < 6 || stem.size() > 19)  // 19 digits always fit in uint64_t
        return false;
    uint64_t v = 0;
    for (char c : stem) {
        if (c < '0' || c > '9')
            return false;
        v = v * 10 + static_cast<uint64_t>(c - '0');
    }
    if (frame_file_name(v, kPng) != name)
        return false;  // leading zeros beyond the 6-digit padding
    index = v;
    return true;
}

std::string type_name(int type) {
    static const char* const kDepths[] = {"8U", "8S", "16U", "16S", "32S", "32F", "64F", "16F"};
    return std::string(kDepths[CV_MAT_DEPTH(type)]) + "C" + std::to_string(CV_MAT_CN(type));
}

std::string size_text(const cv::Size& s) {
    return std::to_string(s.width) + "x" + std::to_string(s.height);
}

// The sorted frame indices of left/ or right/. Ignored: names starting with '.' (e.g. macOS's ._
// files) and names not ending in .png; a .png that is not a frame file name is an error.
Result<std::vector<uint64_t>> list_frames(const fs::path& dir, const std::string& side) {
    const fs::path folder = dir / side;
    std::error_code ec;
    if (!fs::is_directory(folder, ec)) {
        return make_error(Errc::not_found, folder.string() +
                                               ": missing (a take has folders left/ and right/ of "
                                               "NNNNNN.png frames)");
    }
    std::vector<uint64_t> indices;
    fs::directory_iterator it(folder, ec);
    for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.empty() || name[0] == '.' || name.size() < kPng.size() ||
            name.substr(name.size() - kPng.size()) != kPng) {
            continue;
        }
        uint64_t index = 0;
        if (!parse_frame_file_name(name, index)) {
            return make_error(Errc::parse_error,
                              (folder / name).string() +
                                  ": not a frame file name (the pair index in 6 digits, e.g. "
                                  "000042.png; more digits only past 999999)");
        }
        std::error_code type_ec;
        if (!it->is_regular_file(type_ec))
            return make_error(Errc::io_error, (folder / name).string() + ": not a regular file");
        indices.push_back(index);
    }
    if (ec)
        return make_error(Errc::io_error, folder.string() + ": cannot be listed: " + ec.message());
    std::sort(indices.begin(), indices.end());
    return indices;
}

// Every left frame has its right frame and the other way round; indices run 0, 1, ..., n-1.
Result<size_t> check_frames(const fs::path& dir, const std::vector<uint64_t>& left,
                            const std::vector<uint64_t>& right) {
    const auto missing = [&](const char* side, uint64_t index, const std::string& why) {
        return make_error(Errc::not_found, (dir / side / frame_file_name(index, kPng)).string() +
                                               ": missing (" + why + ")");
    };
    size_t i = 0, j = 0;
    while (i < left.size() || j < right.size()) {
        if (j == right.size() || (i < left.size() && left[i] < right[j])) {
            return missing("right", left[i],
                           "left/" + frame_file_name(left[i], kPng) + " has no pair");
        }
        if (i == left.size() || right[j] < left[i]) {
            return missing("left", right[j],
                           "right/" + frame_file_name(right[j], kPng) + " has no pair");
        }
        ++i;
        ++j;
    }
    if (left.empty())
        return missing("left", 0, "a take has at least frame 0, the rest pose");
    for (size_t k = 0; k < left.size(); ++k) {
        if (left[k] != k) {
            return missing("left", k,
                           "frames are numbered 0, 1, 2, ... without gaps; the next present is "
                           "left/" +
                               frame_file_name(left[k], kPng));
        }
    }
    return left.size();
}

Result<cv::Mat> read_png(const fs::path& file, const cv::Size& expected) {
    const std::string name = file.string();
    Result<std::string> bytes = detail::read_file(file, detail::kMaxImageFileBytes);
    if (!bytes)
        return bytes.error();
    static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (bytes->size() < sizeof kSignature ||
        std::memcmp(bytes->data(), kSignature, sizeof kSignature) != 0) {
        return make_error(Errc::parse_error, name + ": not a PNG file (no PNG signature)");
    }
    cv::Mat img;
    try {
        const cv::Mat raw(1, static_cast<int>(bytes->size()), CV_8U, bytes->data());
        img = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error,
                          name + ": cannot be decoded: " + detail::cv_error_text(e));
    }
    if (img.empty())
        return make_error(Errc::parse_error,
                          name + ": cannot be decoded (corrupt or truncated PNG)");
    if (img.type() != CV_8UC1) {
        return make_error(Errc::parse_error,
                          name + ": must be 8-bit single-channel (grayscale), got " +
                              type_name(img.type()) + " (not converted: see docs/take-format.md)");
    }
    if (img.size() != expected) {
        return make_error(Errc::parse_error, name + ": image is " + size_text(img.size()) +
                                                 ", calib.yml says " + size_text(expected));
    }
    return img;
}

Status check_image(const cv::Mat& img, const char* side, const std::string& where,
                   const cv::Size& expected) {
    if (img.empty() || img.type() != CV_8UC1 || img.dims != 2) {
        return make_error(
            Errc::invalid_argument,
            where + ": " + side + " image must be 8-bit single-channel (CV_8UC1), got " +
                (img.empty() ? std::string("an empty image") : type_name(img.type())));
    }
    if (img.size() != expected) {
        return make_error(Errc::invalid_argument, where + ": " + side + " image is " +
                                                      size_text(img.size()) + ", calib.yml says " +
                                                      size_text(expected));
    }
    return {};
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// TakeWriter

struct TakeWriter::Impl {
    fs::path dir;      // the finished take's name
    fs::path partial;  // DIR.partial, where it is written
    StereoCalibration calib;
    std::ofstream frames_csv;
    uint64_t count = 0;
    bool finished = false;
    bool gt_dir = false;
};

TakeWriter::TakeWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TakeWriter::~TakeWriter() = default;  // without finish(): DIR.partial stays, recoverable

uint64_t TakeWriter::frames_written() const {
    return impl_->count;
}

Result<std::unique_ptr<TakeWriter>> TakeWriter::create(const fs::path& dir,
                                                       const StereoCalibration& calib,
                                                       const FabricInfo& fabric) {
    try {
        fs::path final_dir = dir;
        if (!final_dir.has_filename())
            final_dir = final_dir.parent_path();  // "takes/a/" names "takes/a"
        if (final_dir.empty())
            return make_error(Errc::invalid_argument, "take writer: empty take directory name");
        fs::path partial = final_dir;
        partial += ".partial";
        if (Status s = detail::validate_calibration(calib, (final_dir / "calib.yml").string()); !s)
            return make_error(Errc::invalid_argument, s.error().message);
        Result<std::string> fabric_yaml =
            detail::format_fabric_yaml(fabric, (final_dir / "fabric.yml").string());
        if (!fabric_yaml)
            return fabric_yaml.error();
        Result<std::string> take_yaml = detail::format_take_yaml((final_dir / "take.yml").string());
        if (!take_yaml)
            return take_yaml.error();

        std::error_code ec;
        if (fs::exists(fs::symlink_status(final_dir, ec))) {
            return make_error(
                Errc::invalid_argument,
                final_dir.string() + ": already exists (a take is never overwritten)");
        }
        if (fs::exists(fs::symlink_status(partial, ec))) {
            return make_error(
                Errc::invalid_argument,
                partial.string() +
                    ": already exists (a cut-short take: recover or remove it first)");
        }
        if (const fs::path parent = final_dir.parent_path(); !parent.empty()) {
            fs::create_directories(parent, ec);
            if (ec)
                return make_error(Errc::io_error, parent.string() + ": " + ec.message());
        }
        if (!fs::create_directory(partial, ec)) {
            return make_error(ec ? Errc::io_error : Errc::invalid_argument,
                              partial.string() + ": " + (ec ? ec.message() : "already exists"));
        }

        // From here a failure removes DIR.partial again: it holds nothing worth recovering.
        const auto fail = [&partial](Error e) -> Result<std::unique_ptr<TakeWriter>> {
            std::error_code ignored;
            fs::remove_all(partial, ignored);
            return e;
        };
        if (Status s = write_calibration(partial / "calib.yml", calib); !s)
            return fail(s.error());
        if (Status s = detail::write_file(partial / "fabric.yml", *fabric_yaml); !s)
            return fail(s.error());
        if (Status s = detail::write_file(partial / "take.yml", *take_yaml); !s)
            return fail(s.error());
        for (const char* side : {"left", "right"}) {
            if (!fs::create_directory(partial / side, ec))
                return fail(make_error(Errc::io_error, (partial / side).string() + ": " +
                                                           (ec ? ec.message() : "exists")));
        }
        auto impl = std::make_unique<Impl>();
        impl->dir = final_dir;
        impl->partial = partial;
        impl->calib = calib;
        impl->frames_csv.open(partial / "frames.csv", std::ios::binary | std::ios::trunc);
        impl->frames_csv << detail::kFramesCsvHeader << '\n';
        impl->frames_csv.flush();
        if (!impl->frames_csv) {
            return fail(make_error(Errc::io_error,
                                   (partial / "frames.csv").string() + ": cannot be written"));
        }
        return std::unique_ptr<TakeWriter>(new TakeWriter(std::move(impl)));
    } catch (const std::exception& e) {
        return internal_error(dir.string(), e);
    }
}

Status TakeWriter::write_frame(const FrameMeta& meta, const cv::Mat& left, const cv::Mat& right,
                               const std::vector<GroundTruthCorner>* gt) {
    Impl& d = *impl_;
    try {
        const std::string where = d.partial.string();
        if (d.finished)
            return make_error(Errc::unavailable, d.dir.string() + ": take already finished");
        if (meta.index != d.count) {
            return make_error(Errc::invalid_argument,
                              where + ": frame index " + std::to_string(meta.index) +
                                  " out of order, expected " + std::to_string(d.count) +
                                  " (frames are written in order 0, 1, 2, ...)");
        }
        if (Status s = check_image(left, "left", where, d.calib.image_size); !s)
            return s;
        if (Status s = check_image(right, "right", where, d.calib.image_size); !s)
            return s;
        if (gt) {
            for (const GroundTruthCorner& c : *gt) {
                if (!std::isfinite(c.pos_mm.x) || !std::isfinite(c.pos_mm.y) ||
                    !std::isfinite(c.pos_mm.z)) {
                    return make_error(Errc::invalid_argument, where + ": ground truth corner (" +
                                                                  std::to_string(c.u) + ", " +
                                                                  std::to_string(c.v) +
                                                                  ") has a non-finite position");
                }
            }
        }
        // Fast deflate: the box writes at camera rate; size matters less than keeping up.
        const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 1};
        std::vector<uchar> png;
        for (const auto& [side, img] : {std::pair<const char*, const cv::Mat*>{"left", &left},
                                        std::pair<const char*, const cv::Mat*>{"right", &right}}) {
            const fs::path file = d.partial / side / frame_file_name(meta.index, kPng);
            try {
                if (!cv::imencode(".png", *img, png, params))
                    return make_error(Errc::internal, file.string() + ": PNG encoding failed");
            } catch (const cv::Exception& e) {
                return make_error(Errc::internal, file.string() + ": PNG encoding failed: " +
                                                      detail::cv_error_text(e));
            }
            if (Status s = detail::write_file(
                    file, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
                !s) {
                return s;
            }
        }
        if (gt) {
            const fs::path gt_dir = d.partial / "gt";
            if (!d.gt_dir) {
                std::error_code ec;
                fs::create_directory(gt_dir, ec);
                if (ec)
                    return make_error(Errc::io_error, gt_dir.string() + ": " + ec.message());
                d.gt_dir = true;
            }
            if (Status s = detail::write_file(gt_dir / frame_file_name(meta.index, kCsv),
                                              detail::format_ground_truth_csv(*gt));
                !s) {
                return s;
            }
        }
        // The row last: a row in frames.csv means the whole pair (and its ground truth) is on disk.
        d.frames_csv << detail::format_frames_csv_row(meta);
        d.frames_csv.flush();
        if (!d.frames_csv)
            return make_error(Errc::io_error,
                              (d.partial / "frames.csv").string() + ": write failed");
        ++d.count;
        return {};
    } catch (const std::exception& e) {
        return internal_error(d.partial.string(), e);
    }
}

Status TakeWriter::finish() {
    Impl& d = *impl_;
    try {
        if (d.finished)
            return make_error(Errc::unavailable, d.dir.string() + ": take already finished");
        if (d.count == 0) {
            return make_error(Errc::invalid_argument,
                              d.partial.string() +
                                  ": no frames written (a take has at least frame 0, the rest "
                                  "pose); left in place as " +
                                  d.partial.string());
        }
        d.frames_csv.flush();
        if (!d.frames_csv)
            return make_error(Errc::io_error,
                              (d.partial / "frames.csv").string() + ": write failed");
        std::error_code ec;
        if (fs::exists(fs::symlink_status(d.dir, ec))) {
            return make_error(Errc::invalid_argument,
                              d.dir.string() +
                                  ": already exists (created while writing); the take "
                                  "stays in " +
                                  d.partial.string());
        }
        fs::rename(d.partial, d.dir, ec);
        if (ec) {
            return make_error(Errc::io_error, d.partial.string() + ": cannot be renamed to " +
                                                  d.dir.string() + ": " + ec.message());
        }
        d.finished = true;
        d.frames_csv.close();  // everything was flushed above; the take is already in place
        return {};
    } catch (const std::exception& e) {
        return internal_error(d.dir.string(), e);
    }
}

// ---------------------------------------------------------------------------------------------
// TakeReader

struct TakeReader::Impl {
    fs::path dir;
    StereoCalibration calib;
    FabricInfo fabric;
    std::vector<FrameMeta> meta;  // one per frame; index only when there is no frames.csv
    bool has_metadata = false;
    bool has_ground_truth = false;
};

TakeReader::TakeReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TakeReader::~TakeReader() = default;

const fs::path& TakeReader::dir() const {
    return impl_->dir;
}
const StereoCalibration& TakeReader::calibration() const {
    return impl_->calib;
}
const FabricInfo& TakeReader::fabric() const {
    return impl_->fabric;
}
size_t TakeReader::frame_count() const {
    return impl_->meta.size();
}
bool TakeReader::has_metadata() const {
    return impl_->has_metadata;
}
bool TakeReader::has_ground_truth() const {
    return impl_->has_ground_truth;
}

const FrameMeta& TakeReader::meta(size_t index) const {
    // Precondition index < frame_count(). Past it, an all-zero record rather than an exception
    // (core never throws) or undefined behaviour.
    static const FrameMeta kNone{};
    return index < impl_->meta.size() ? impl_->meta[index] : kNone;
}

Result<std::unique_ptr<TakeReader>> TakeReader::open(const fs::path& dir) {
    try {
        auto d = std::make_unique<Impl>();
        d->dir = dir;
        std::error_code ec;
        if (!fs::is_directory(dir, ec))
            return make_error(Errc::not_found, dir.string() + ": no such take directory");

        // take.yml first: a newer version may lay out the rest differently.
        const fs::path take_yml = dir / "take.yml";
        if (fs::exists(fs::symlink_status(take_yml, ec))) {
            Result<std::string> text = detail::read_file(take_yml, detail::kMaxYamlBytes);
            if (!text)
                return text.error();
            Result<int> version = detail::parse_take_yaml(*text, take_yml.string());
            if (!version)
                return version.error();
        }
        Result<StereoCalibration> calib = read_calibration(dir / "calib.yml");
        if (!calib)
            return calib.error();
        d->calib = std::move(*calib);

        const fs::path fabric_yml = dir / "fabric.yml";
        Result<std::string> fabric_text = detail::read_file(fabric_yml, detail::kMaxYamlBytes);
        if (!fabric_text)
            return fabric_text.error();
        Result<FabricInfo> fabric = detail::parse_fabric_yaml(*fabric_text, fabric_yml.string());
        if (!fabric)
            return fabric.error();
        d->fabric = *fabric;

        Result<std::vector<uint64_t>> left = list_frames(dir, "left");
        if (!left)
            return left.error();
        Result<std::vector<uint64_t>> right = list_frames(dir, "right");
        if (!right)
            return right.error();
        Result<size_t> count = check_frames(dir, *left, *right);
        if (!count)
            return count.error();

        const fs::path frames_csv = dir / "frames.csv";
        if (fs::exists(fs::symlink_status(frames_csv, ec))) {
            Result<std::string> text = detail::read_file(frames_csv, detail::kMaxCsvBytes);
            if (!text)
                return text.error();
            Result<std::vector<FrameMeta>> rows =
                detail::parse_frames_csv(*text, frames_csv.string());
            if (!rows)
                return rows.error();
            if (rows->size() < *count) {
                return make_error(Errc::parse_error,
                                  frames_csv.string() + ": " + std::to_string(rows->size()) +
                                      " rows, but the take has " + std::to_string(*count) +
                                      " frames (no row for frame " + std::to_string(rows->size()) +
                                      ")");
            }
            if (rows->size() > *count) {
                return make_error(Errc::parse_error,
                                  frames_csv.string() + ":" + std::to_string(*count + 2) +
                                      ": a row for frame " + std::to_string(*count) +
                                      ", but the take has " + std::to_string(*count) +
                                      " frames (no left/" + frame_file_name(*count, kPng) + ")");
            }
            d->meta = std::move(*rows);
            d->has_metadata = true;
        } else {
            d->meta.resize(*count);
            for (size_t i = 0; i < *count; ++i)
                d->meta[i].index = i;
        }
        d->has_ground_truth = fs::is_directory(dir / "gt", ec);
        return std::unique_ptr<TakeReader>(new TakeReader(std::move(d)));
    } catch (const std::exception& e) {
        return internal_error(dir.string(), e);
    }
}

Result<TakeFrame> TakeReader::read_frame(size_t index) const {
    const Impl& d = *impl_;
    try {
        if (index >= d.meta.size()) {
            return make_error(Errc::invalid_argument,
                              d.dir.string() + ": frame " + std::to_string(index) +
                                  " out of range (the take has " + std::to_string(d.meta.size()) +
                                  " frames)");
        }
        TakeFrame frame;
        frame.meta = d.meta[index];
        const std::string name = frame_file_name(index, kPng);
        Result<cv::Mat> left = read_png(d.dir / "left" / name, d.calib.image_size);
        if (!left)
            return left.error();
        Result<cv::Mat> right = read_png(d.dir / "right" / name, d.calib.image_size);
        if (!right)
            return right.error();
        frame.left = std::move(*left);
        frame.right = std::move(*right);
        return frame;
    } catch (const std::exception& e) {
        return internal_error(d.dir.string(), e);
    }
}

Result<std::vector<GroundTruthCorner>> TakeReader::read_ground_truth(size_t index) const {
    const Impl& d = *impl_;
    try {
        if (index >= d.meta.size()) {
            return make_error(Errc::invalid_argument,
                              d.dir.string() + ": frame " + std::to_string(index) +
                                  " out of range (the take has " + std::to_string(d.meta.size()) +
                                  " frames)");
        }
        const fs::path file = d.dir / "gt" / frame_file_name(index, kCsv);
        Result<std::string> text = detail::read_file(file, detail::kMaxCsvBytes);
        if (!text)
            return text.error();
        return detail::parse_ground_truth_csv(*text, file.string());
    } catch (const std::exception& e) {
        return internal_error(d.dir.string(), e);
    }
}

}  // namespace skincap::core
