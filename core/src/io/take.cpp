// SPDX-License-Identifier: Apache-2.0
// The take folder: TakeWriter and TakeReader. The one spec is docs/take-format.md; change both
// together.
#include "skincap/core/io/take.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/io/calibration_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string_view>
#include <system_error>

#include "take_internal.hpp"

namespace skincap::core {

namespace fs = std::filesystem;

namespace {

constexpr std::string_view kPng = ".png";
constexpr std::string_view kPgm = ".pgm";
constexpr std::string_view kCsv = ".csv";

// The frames' extension.
std::string_view ext_of(ImageFormat format) {
    return format == ImageFormat::pgm ? kPgm : kPng;
}

// "PNG" or "PGM", for messages.
const char* label_of(ImageFormat format) {
    return format == ImageFormat::pgm ? "PGM" : "PNG";
}

Error internal_error(const std::string& where, const std::exception& e) {
    return make_error(Errc::internal, where + ": " + e.what());
}

}  // namespace

namespace detail {

Result<FabricInfo> parse_fabric_yaml(std::string_view text, const std::string& file) {
    return parse_yaml(text, file, [&](cv::FileStorage& storage) -> Result<FabricInfo> {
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
        // Optional: absent in takes from before the seam, and on an open fabric.
        const cv::FileNode around = storage["around_squares"];
        if (!around.empty()) {
            Result<int64_t> n = yaml_int(around, file, "around_squares", 0, 32767);
            if (!n)
                return n.error();
            if (*n != 0 && *n < kMinGridPeriod)
                return key_error(file, "around_squares",
                                 "must be 0 (open) or >= " + std::to_string(kMinGridPeriod) +
                                     ", got " + std::to_string(*n));
            fabric.around_squares = int(*n);
        }
        return fabric;
    });
}

Result<std::string> format_fabric_yaml(const FabricInfo& fabric, const std::string& file) {
    if (!(fabric.square_mm > 0) || !std::isfinite(fabric.square_mm)) {
        return make_error(Errc::invalid_argument,
                          file + ": key 'square_mm' must be finite and > 0, got " +
                              std::to_string(fabric.square_mm));
    }
    if (!grid_period_ok(fabric.around_squares, 32767)) {
        return make_error(Errc::invalid_argument,
                          file + ": key 'around_squares' must be 0 or 3..32767, got " +
                              std::to_string(fabric.around_squares));
    }
    try {
        cv::FileStorage storage(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                            cv::FileStorage::FORMAT_YAML);
        storage.writeComment("skincap fabric (docs/take-format.md): checker square at rest [mm]");
        storage << "square_mm" << fabric.square_mm;
        if (fabric.around_squares > 0)
            storage << "around_squares" << fabric.around_squares;
        return release_yaml(storage, file);
    } catch (const cv::Exception& e) {
        return make_error(Errc::internal, file + ": YAML writing failed: " + cv_error_text(e));
    }
}

const char* image_format_name(ImageFormat format) {
    return format == ImageFormat::pgm ? "pgm" : "png";
}

Result<TakeYaml> parse_take_yaml(std::string_view text, const std::string& file) {
    return parse_yaml(text, file, [&](cv::FileStorage& storage) -> Result<TakeYaml> {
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
        TakeYaml out;
        out.version = static_cast<int>(*v);
        // Optional (version 1 takes written before PGM existed have none): absent means png.
        const cv::FileNode format = storage["image_format"];
        if (!format.empty() && !format.isNone()) {
            const std::string value = format.isString() ? format.string() : std::string();
            if (value == "png") {
                out.image_format = ImageFormat::png;
            } else if (value == "pgm") {
                out.image_format = ImageFormat::pgm;
            } else {
                return key_error(file, "image_format",
                                 format.isString() ? "must be png or pgm, got '" + value + "'"
                                                   : std::string("must be png or pgm"));
            }
        }
        return out;
    });
}

Result<std::string> format_take_yaml(ImageFormat format, const std::string& file) {
    try {
        cv::FileStorage storage(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                            cv::FileStorage::FORMAT_YAML);
        storage.writeComment("skincap take (docs/take-format.md)");
        storage << "skincap_take_version" << kTakeVersion;
        storage << "image_format" << image_format_name(format);
        return release_yaml(storage, file);
    } catch (const cv::Exception& e) {
        return make_error(Errc::internal, file + ": YAML writing failed: " + cv_error_text(e));
    }
}

namespace {

// Netpbm's header whitespace: blank, TAB, CR, LF, VT, FF.
bool is_pgm_space(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

// Whitespace and '#' comments (to the end of the line) between the header's fields.
void skip_pgm_separators(std::string_view b, size_t& pos) {
    while (pos < b.size()) {
        if (is_pgm_space(b[pos])) {
            ++pos;
        } else if (b[pos] == '#') {
            while (pos < b.size() && b[pos] != '\n' && b[pos] != '\r')
                ++pos;
        } else {
            break;
        }
    }
}

}  // namespace

Result<PgmHeader> check_pgm(std::string_view b, const std::string& file) {
    if (b.size() < 2 || b[0] != 'P' || b[1] != '5') {
        if (b.size() >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '7') {
            return make_error(Errc::parse_error, file + ": netpbm type P" + std::string(1, b[1]) +
                                                     ", a take's PGM frames are binary "
                                                     "grayscale (P5)");
        }
        return make_error(Errc::parse_error, file + ": not a PGM file (no P5 signature)");
    }
    size_t pos = 2;
    const auto header_error = [&](const std::string& what) {
        return make_error(Errc::parse_error, file + ": PGM header: " + what);
    };
    // One header number: separators before it (at least one), then decimal digits.
    const auto number = [&](const char* what, int64_t max, int64_t& value) -> Status {
        const size_t before = pos;
        skip_pgm_separators(b, pos);
        if (pos == before && pos < b.size())
            return header_error(std::string("no whitespace before the ") + what);
        if (pos == b.size())
            return header_error(std::string("ends before the ") + what + " (truncated)");
        if (b[pos] < '0' || b[pos] > '9')
            return header_error(std::string("the ") + what + " is not a decimal number");
        value = 0;
        while (pos < b.size() && b[pos] >= '0' && b[pos] <= '9') {
            value = value * 10 + (b[pos] - '0');
            if (value > max) {
                return header_error(std::string("the ") + what + " is over " + std::to_string(max));
            }
            ++pos;
        }
        return {};
    };
    int64_t width = 0, height = 0, maxval = 0;
    if (Status s = number("width", kMaxImageSide, width); !s)
        return s.error();
    if (Status s = number("height", kMaxImageSide, height); !s)
        return s.error();
    if (Status s = number("maxval", 65535, maxval); !s)
        return s.error();
    if (width == 0 || height == 0)
        return header_error("image is " + std::to_string(width) + "x" + std::to_string(height));
    if (maxval == 0)
        return header_error("maxval 0");
    // Exactly one whitespace character ends the header; the pixels follow.
    if (pos == b.size())
        return header_error("ends after the maxval (truncated)");
    if (!is_pgm_space(b[pos]))
        return header_error("no whitespace after the maxval");
    ++pos;
    if (maxval != 255) {
        return make_error(Errc::parse_error,
                          file + ": maxval " + std::to_string(maxval) +
                              ", a take's frames are 8-bit with maxval 255 (" +
                              (maxval > 255 ? "16-bit" : "other maxvals") +
                              " refused, not converted: see docs/take-format.md)");
    }
    const size_t pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
    const size_t have = b.size() - pos;
    if (have < pixels) {
        return make_error(Errc::parse_error, file + ": truncated: " + std::to_string(have) +
                                                 " bytes of pixels, " + std::to_string(width) +
                                                 "x" + std::to_string(height) + " needs " +
                                                 std::to_string(pixels));
    }
    if (have > pixels) {
        return make_error(Errc::parse_error, file + ": " + std::to_string(have - pixels) +
                                                 " bytes after the image (a frame file holds "
                                                 "one image)");
    }
    PgmHeader h;
    h.width = static_cast<int>(width);
    h.height = static_cast<int>(height);
    h.maxval = static_cast<int>(maxval);
    h.data_offset = pos;
    return h;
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

// The index of a frame file name, if `name` is exactly frame_file_name(index, ext).
bool parse_frame_file_name(std::string_view name, std::string_view ext, uint64_t& index) {
    if (name.size() <= ext.size() || name.substr(name.size() - ext.size()) != ext)
        return false;
    const std::string_view stem = name.substr(0, name.size() - ext.size());
    if (stem.size() < 6 || stem.size() > 19)  // 19 digits always fit in uint64_t
        return false;
    uint64_t v = 0;
    for (char c : stem) {
        if (c < '0' || c > '9')
            return false;
        v = v * 10 + static_cast<uint64_t>(c - '0');
    }
    if (frame_file_name(v, ext) != name)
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

struct FrameFile {
    uint64_t index = 0;
    ImageFormat format = ImageFormat::png;
};

// The frame files of left/ or right/, sorted by index. Ignored: names starting with '.' (e.g.
// macOS's ._ files) and names ending in neither .png nor .pgm; a .png or .pgm that is not a frame
// file name is an error.
Result<std::vector<FrameFile>> list_frames(const fs::path& dir, const std::string& side) {
    const fs::path folder = dir / side;
    std::error_code ec;
    if (!fs::is_directory(folder, ec)) {
        return make_error(Errc::not_found, folder.string() +
                                               ": missing (a take has folders left/ and right/ of "
                                               "NNNNNN.png or NNNNNN.pgm frames)");
    }
    const auto has_ext = [](const std::string& name, std::string_view ext) {
        return name.size() >= ext.size() && name.substr(name.size() - ext.size()) == ext;
    };
    std::vector<FrameFile> frames;
    fs::directory_iterator it(folder, ec);
    for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.empty() || name[0] == '.')
            continue;
        FrameFile f;
        if (has_ext(name, kPng))
            f.format = ImageFormat::png;
        else if (has_ext(name, kPgm))
            f.format = ImageFormat::pgm;
        else
            continue;
        if (!parse_frame_file_name(name, ext_of(f.format), f.index)) {
            return make_error(Errc::parse_error,
                              (folder / name).string() +
                                  ": not a frame file name (the pair index in 6 digits, e.g. "
                                  "000042" +
                                  std::string(ext_of(f.format)) +
                                  "; more digits only past 999999)");
        }
        std::error_code type_ec;
        if (!it->is_regular_file(type_ec))
            return make_error(Errc::io_error, (folder / name).string() + ": not a regular file");
        frames.push_back(f);
    }
    if (ec)
        return make_error(Errc::io_error, folder.string() + ": cannot be listed: " + ec.message());
    std::sort(frames.begin(), frames.end(), [](const FrameFile& a, const FrameFile& b) {
        return a.index != b.index ? a.index < b.index : a.format < b.format;
    });
    return frames;
}

// The one format of a take's frames. Every file must have it (a mixed folder names a file of
// each), and so must take.yml's image_format if it states one; without frames, take.yml's or png.
Result<ImageFormat> frames_format(const fs::path& dir, const std::vector<FrameFile>& left,
                                  const std::vector<FrameFile>& right,
                                  const std::optional<ImageFormat>& stated,
                                  const fs::path& take_yml) {
    // The first file of each format, left before right, lowest index first.
    std::optional<fs::path> first[2];
    std::optional<ImageFormat> reference;  // the format of the first file
    for (const auto& [side, frames] :
         {std::pair<const char*, const std::vector<FrameFile>*>{"left", &left},
          std::pair<const char*, const std::vector<FrameFile>*>{"right", &right}}) {
        for (const FrameFile& f : *frames) {
            auto& slot = first[static_cast<int>(f.format)];
            if (!slot)
                slot = dir / side / frame_file_name(f.index, ext_of(f.format));
            if (!reference)
                reference = f.format;
        }
    }
    if (!reference)
        return stated.value_or(ImageFormat::png);
    const ImageFormat other = *reference == ImageFormat::png ? ImageFormat::pgm : ImageFormat::png;
    if (first[static_cast<int>(other)]) {
        return make_error(Errc::parse_error, first[static_cast<int>(other)]->string() + ": a " +
                                                 label_of(other) + " frame in a take of " +
                                                 label_of(*reference) + " frames (" +
                                                 first[static_cast<int>(*reference)]->string() +
                                                 "); a take's frames are all PNG or all PGM");
    }
    if (stated && *stated != *reference) {
        return make_error(Errc::parse_error,
                          first[static_cast<int>(*reference)]->string() + ": a " +
                              label_of(*reference) + " frame, but " + take_yml.string() +
                              " says image_format: " + detail::image_format_name(*stated));
    }
    return *reference;
}

// Every left frame has its right frame and the other way round; indices run 0, 1, ..., n-1.
Result<size_t> check_frames(const fs::path& dir, const std::vector<FrameFile>& left_files,
                            const std::vector<FrameFile>& right_files, std::string_view ext) {
    std::vector<uint64_t> left, right;
    for (const FrameFile& f : left_files)
        left.push_back(f.index);
    for (const FrameFile& f : right_files)
        right.push_back(f.index);
    const auto missing = [&](const char* side, uint64_t index, const std::string& why) {
        return make_error(Errc::not_found, (dir / side / frame_file_name(index, ext)).string() +
                                               ": missing (" + why + ")");
    };
    size_t i = 0, j = 0;
    while (i < left.size() || j < right.size()) {
        if (j == right.size() || (i < left.size() && left[i] < right[j])) {
            return missing("right", left[i],
                           "left/" + frame_file_name(left[i], ext) + " has no pair");
        }
        if (i == left.size() || right[j] < left[i]) {
            return missing("left", right[j],
                           "right/" + frame_file_name(right[j], ext) + " has no pair");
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
                               frame_file_name(left[k], ext));
        }
    }
    return left.size();
}

// Reads one frame file and checks it: the format's signature (and, for PGM, the whole header and
// data length), then decodes it and checks type and size.
Result<cv::Mat> read_image(const fs::path& file, const cv::Size& expected, ImageFormat format) {
    const std::string name = file.string();
    Result<std::string> bytes = read_file(file, detail::kMaxImageFileBytes);
    if (!bytes)
        return bytes.error();
    if (format == ImageFormat::png) {
        static constexpr unsigned char kSignature[8] = {0x89, 'P',  'N',  'G',
                                                        '\r', '\n', 0x1a, '\n'};
        if (bytes->size() < sizeof kSignature ||
            std::memcmp(bytes->data(), kSignature, sizeof kSignature) != 0) {
            return make_error(Errc::parse_error, name + ": not a PNG file (no PNG signature)");
        }
    } else {
        Result<detail::PgmHeader> header = detail::check_pgm(*bytes, name);
        if (!header)
            return header.error();
    }
    cv::Mat img;
    try {
        const cv::Mat raw(1, static_cast<int>(bytes->size()), CV_8U, bytes->data());
        img = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, name + ": cannot be decoded: " + cv_error_text(e));
    }
    if (img.empty())
        return make_error(Errc::parse_error, name + ": cannot be decoded (corrupt or truncated " +
                                                 label_of(format) + ")");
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
    ImageFormat format = ImageFormat::png;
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
                                                       const FabricInfo& fabric,
                                                       const TakeWriterOptions& options) {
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
        if (options.format != ImageFormat::png && options.format != ImageFormat::pgm) {
            return make_error(Errc::invalid_argument,
                              final_dir.string() + ": unknown image format " +
                                  std::to_string(static_cast<int>(options.format)));
        }
        Result<std::string> take_yaml =
            detail::format_take_yaml(options.format, (final_dir / "take.yml").string());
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
        if (Status s = write_file(partial / "fabric.yml", *fabric_yaml); !s)
            return fail(s.error());
        if (Status s = write_file(partial / "take.yml", *take_yaml); !s)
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
        impl->format = options.format;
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

Status TakeWriter::write_frame(const PairMeta& meta, const cv::Mat& left, const cv::Mat& right,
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
        // PNG: fast deflate, the box writes at camera rate and size matters less than keeping up
        // (still ~40 ms an image). PGM: binary P5 (OpenCV's default, asked for explicitly), no
        // compression at all.
        const bool pgm = d.format == ImageFormat::pgm;
        const std::vector<int> params = pgm ? std::vector<int>{cv::IMWRITE_PXM_BINARY, 1}
                                            : std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 1};
        const std::string_view ext = ext_of(d.format);
        const std::string what = std::string(label_of(d.format)) + " encoding failed";
        std::vector<uchar> encoded;
        for (const auto& [side, img] : {std::pair<const char*, const cv::Mat*>{"left", &left},
                                        std::pair<const char*, const cv::Mat*>{"right", &right}}) {
            const fs::path file = d.partial / side / frame_file_name(meta.index, ext);
            try {
                if (!cv::imencode(std::string(ext), *img, encoded, params))
                    return make_error(Errc::internal, file.string() + ": " + what);
            } catch (const cv::Exception& e) {
                return make_error(Errc::internal,
                                  file.string() + ": " + what + ": " + cv_error_text(e));
            }
            if (Status s =
                    write_file(file, std::string_view(reinterpret_cast<const char*>(encoded.data()),
                                                      encoded.size()));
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
            if (Status s = write_file(gt_dir / frame_file_name(meta.index, kCsv),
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
    std::vector<PairMeta> meta;  // one per frame; index only when there is no frames.csv
    ImageFormat format = ImageFormat::png;
    bool has_metadata = false;
    bool has_ground_truth = false;

    Status check_index(size_t index) const {
        if (index < meta.size())
            return {};
        return make_error(Errc::invalid_argument, dir.string() + ": frame " +
                                                      std::to_string(index) +
                                                      " out of range (the take has " +
                                                      std::to_string(meta.size()) + " frames)");
    }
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
ImageFormat TakeReader::image_format() const {
    return impl_->format;
}

const PairMeta& TakeReader::meta(size_t index) const {
    // Precondition index < frame_count(). Past it, an all-zero record rather than an exception
    // (core never throws) or undefined behaviour.
    static const PairMeta kNone{};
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
        std::optional<ImageFormat> stated_format;
        if (fs::exists(fs::symlink_status(take_yml, ec))) {
            Result<std::string> text = read_file(take_yml, kMaxYamlBytes);
            if (!text)
                return text.error();
            Result<detail::TakeYaml> take = detail::parse_take_yaml(*text, take_yml.string());
            if (!take)
                return take.error();
            stated_format = take->image_format;
        }
        Result<StereoCalibration> calib = read_calibration(dir / "calib.yml");
        if (!calib)
            return calib.error();
        d->calib = std::move(*calib);

        const fs::path fabric_yml = dir / "fabric.yml";
        Result<std::string> fabric_text = read_file(fabric_yml, kMaxYamlBytes);
        if (!fabric_text)
            return fabric_text.error();
        Result<FabricInfo> fabric = detail::parse_fabric_yaml(*fabric_text, fabric_yml.string());
        if (!fabric)
            return fabric.error();
        d->fabric = *fabric;

        Result<std::vector<FrameFile>> left = list_frames(dir, "left");
        if (!left)
            return left.error();
        Result<std::vector<FrameFile>> right = list_frames(dir, "right");
        if (!right)
            return right.error();
        Result<ImageFormat> format = frames_format(dir, *left, *right, stated_format, take_yml);
        if (!format)
            return format.error();
        d->format = *format;
        const std::string_view ext = ext_of(d->format);
        Result<size_t> count = check_frames(dir, *left, *right, ext);
        if (!count)
            return count.error();

        const fs::path frames_csv = dir / "frames.csv";
        if (fs::exists(fs::symlink_status(frames_csv, ec))) {
            Result<std::string> text = read_file(frames_csv, detail::kMaxCsvBytes);
            if (!text)
                return text.error();
            Result<std::vector<PairMeta>> rows =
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
                                      " frames (no left/" + frame_file_name(*count, ext) + ")");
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
        if (Status s = d.check_index(index); !s)
            return s.error();
        TakeFrame frame;
        frame.meta = d.meta[index];
        const std::string name = frame_file_name(index, ext_of(d.format));
        Result<cv::Mat> left = read_image(d.dir / "left" / name, d.calib.image_size, d.format);
        if (!left)
            return left.error();
        Result<cv::Mat> right = read_image(d.dir / "right" / name, d.calib.image_size, d.format);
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
        if (Status s = d.check_index(index); !s)
            return s.error();
        const fs::path file = d.dir / "gt" / frame_file_name(index, kCsv);
        Result<std::string> text = read_file(file, detail::kMaxCsvBytes);
        if (!text)
            return text.error();
        return detail::parse_ground_truth_csv(*text, file.string());
    } catch (const std::exception& e) {
        return internal_error(d.dir.string(), e);
    }
}

}  // namespace skincap::core
