// SPDX-License-Identifier: Apache-2.0
// The take format (docs/take-format.md): TakeWriter, TakeReader and every refusal they make.
#include "skincap/core/io/calibration_file.hpp"
#include "skincap/core/io/take.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "../temp_dir.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

namespace skincap::core {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A fresh directory per test, named after this suite.
class TempDir : public skincap::test::TempDir {
  public:
    TempDir() : skincap::test::TempDir("skincap_take") {}
};

constexpr int kWidth = 64, kHeight = 48;

StereoCalibration sample_calibration() {
    StereoCalibration c;
    c.image_size = cv::Size(kWidth, kHeight);
    c.M1 = cv::Matx33d(80, 0, 31.5, 0, 80, 23.5, 0, 0, 1);
    c.M2 = cv::Matx33d(81, 0, 32.5, 0, 81, 24.5, 0, 0, 1);
    c.D1 = cv::Mat::zeros(1, 5, CV_64F);
    c.D2 = (cv::Mat_<double>(1, 5) << -0.05, 0.01, 0, 0, 0);
    cv::Matx33d r;
    cv::Rodrigues(cv::Vec3d(0, -0.1, 0), r);
    c.R = r;
    c.T_mm = cv::Vec3d(-100, 0, 2.5);
    return c;
}

FabricInfo sample_fabric() {
    FabricInfo f;
    f.square_mm = 19.75;
    return f;
}

// A deterministic 8-bit pattern that differs per frame and side.
cv::Mat pattern(int seed, cv::Size size = cv::Size(kWidth, kHeight)) {
    cv::Mat img(size, CV_8UC1);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x)
            img.at<uint8_t>(y, x) = static_cast<uint8_t>(x * 7 + y * 13 + seed * 31);
    }
    return img;
}

PairMeta sample_meta(uint64_t i) {
    PairMeta m;
    m.index = i;
    m.trigger_seq = 1000 + i;
    m.trigger_ns = -5 + static_cast<int64_t>(i) * 16'666'667;
    m.left_ts_ns = std::numeric_limits<int64_t>::max() - static_cast<int64_t>(i);
    m.right_ts_ns = std::numeric_limits<int64_t>::min() + static_cast<int64_t>(i);
    m.left_seq = std::numeric_limits<uint64_t>::max() - i;
    m.right_seq = 7 * i;
    m.exposure_us = std::numeric_limits<uint32_t>::max() - static_cast<uint32_t>(i);
    return m;
}

std::vector<GroundTruthCorner> sample_gt(uint64_t i) {
    std::vector<GroundTruthCorner> gt;
    for (int k = 0; k < 4; ++k) {
        GroundTruthCorner c;
        c.u = k - 1;
        c.v = -2 * k + static_cast<int>(i);
        c.pos_mm = cv::Point3d(1.0 / 3.0 + k, -0.0 - 1e-7 * k, 1234.5678901234567 + 1e5 * i);
        c.vis_left = k % 2 == 0;
        c.vis_right = k >= 2;
        c.angle_deg[0] = 12.25 * k;  // the writer keeps 0.01 deg
        c.angle_deg[1] = 180.0 - 0.5 * k;
        c.seen[0] = k != 1;
        c.seen[1] = k >= 1;
        gt.push_back(c);
    }
    return gt;
}

void write_text(const fs::path& file, const std::string& text) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out << text;
}

std::string read_text(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// Writes a finished take of `n` frames with metadata, and ground truth if asked.
void write_take(const fs::path& dir, int n, bool with_gt, ImageFormat format = ImageFormat::png) {
    TakeWriterOptions options;
    options.format = format;
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric(), options);
    ASSERT_TRUE(w.ok()) << w.error().message;
    for (int i = 0; i < n; ++i) {
        const auto gt = sample_gt(i);
        Status s = (*w)->write_frame(sample_meta(i), pattern(2 * i), pattern(2 * i + 1),
                                     with_gt ? &gt : nullptr);
        ASSERT_TRUE(s.ok()) << s.error().message;
    }
    Status s = (*w)->finish();
    ASSERT_TRUE(s.ok()) << s.error().message;
}

// A take as another camera system would leave it: calib.yml, fabric.yml and image pairs only
// (written by OpenCV's imwrite, as .png or .pgm).
void write_foreign_take(const fs::path& dir, int n, const char* ext = "png") {
    fs::create_directories(dir / "left");
    fs::create_directories(dir / "right");
    ASSERT_TRUE(write_calibration(dir / "calib.yml", sample_calibration()).ok());
    write_text(dir / "fabric.yml", "square_mm: 25\n");
    for (int i = 0; i < n; ++i) {
        char name[16];
        std::snprintf(name, sizeof name, "%06d.%s", i, ext);
        ASSERT_TRUE(cv::imwrite((dir / "left" / name).string(), pattern(2 * i)));
        ASSERT_TRUE(cv::imwrite((dir / "right" / name).string(), pattern(2 * i + 1)));
    }
}

Error open_error(const fs::path& dir) {
    auto r = TakeReader::open(dir);
    EXPECT_FALSE(r.ok()) << "open() accepted " << dir;
    return r.ok() ? Error{} : r.error();
}

void expect_meta_eq(const PairMeta& a, const PairMeta& b) {
    EXPECT_EQ(a.index, b.index);
    EXPECT_EQ(a.trigger_seq, b.trigger_seq);
    EXPECT_EQ(a.trigger_ns, b.trigger_ns);
    EXPECT_EQ(a.left_ts_ns, b.left_ts_ns);
    EXPECT_EQ(a.right_ts_ns, b.right_ts_ns);
    EXPECT_EQ(a.left_seq, b.left_seq);
    EXPECT_EQ(a.right_seq, b.right_seq);
    EXPECT_EQ(a.exposure_us, b.exposure_us);
}

// ---------------------------------------------------------------------------------------------
// Round trips

TEST(Take, RoundTripWithMetadataAndGroundTruth) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 3, true);
    EXPECT_TRUE(fs::is_directory(dir));
    EXPECT_FALSE(fs::exists(tmp.path() / "take.partial"));
    EXPECT_THAT(read_text(dir / "take.yml"), HasSubstr("skincap_take_version: 1"));

    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const TakeReader& take = **r;
    EXPECT_EQ(take.dir(), dir);
    EXPECT_EQ(take.frame_count(), 3u);
    EXPECT_TRUE(take.has_metadata());
    EXPECT_TRUE(take.has_ground_truth());
    EXPECT_EQ(take.fabric().square_mm, 19.75);
    EXPECT_EQ(take.calibration().image_size, cv::Size(kWidth, kHeight));
    EXPECT_EQ(take.calibration().R, sample_calibration().R);
    EXPECT_EQ(take.calibration().T_mm, sample_calibration().T_mm);
    for (size_t i = 0; i < 3; ++i) {
        expect_meta_eq(take.meta(i), sample_meta(i));
        auto f = take.read_frame(i);
        ASSERT_TRUE(f.ok()) << f.error().message;
        expect_meta_eq(f->meta, sample_meta(i));
        ASSERT_EQ(f->left.type(), CV_8UC1);
        EXPECT_EQ(cv::norm(f->left, pattern(2 * i), cv::NORM_INF), 0);
        EXPECT_EQ(cv::norm(f->right, pattern(2 * i + 1), cv::NORM_INF), 0);

        auto gt = take.read_ground_truth(i);
        ASSERT_TRUE(gt.ok()) << gt.error().message;
        const auto want = sample_gt(i);
        ASSERT_EQ(gt->size(), want.size());
        for (size_t k = 0; k < want.size(); ++k) {
            EXPECT_EQ((*gt)[k].u, want[k].u);
            EXPECT_EQ((*gt)[k].v, want[k].v);
            EXPECT_EQ((*gt)[k].pos_mm, want[k].pos_mm);  // exact: positions round-trip
            EXPECT_EQ((*gt)[k].vis_left, want[k].vis_left);
            EXPECT_EQ((*gt)[k].vis_right, want[k].vis_right);
            EXPECT_EQ((*gt)[k].angle_deg[0], want[k].angle_deg[0]);
            EXPECT_EQ((*gt)[k].angle_deg[1], want[k].angle_deg[1]);
            EXPECT_EQ((*gt)[k].seen[0], want[k].seen[0]);
            EXPECT_EQ((*gt)[k].seen[1], want[k].seen[1]);
        }
    }
}

TEST(Take, RoundTripWithoutGroundTruth) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 3, false);
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_TRUE((*r)->has_metadata());
    EXPECT_FALSE((*r)->has_ground_truth());
    EXPECT_FALSE(fs::exists(dir / "gt"));
    auto gt = (*r)->read_ground_truth(0);
    ASSERT_FALSE(gt.ok());
    EXPECT_EQ(gt.error().code, Errc::not_found);
    EXPECT_THAT(gt.error().message, HasSubstr("000000.csv"));
}

TEST(Take, GroundTruthForSomeFramesOnly) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    {
        auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
        ASSERT_TRUE(w.ok()) << w.error().message;
        const std::vector<GroundTruthCorner> empty;
        const auto gt = sample_gt(1);
        ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
        ASSERT_TRUE((*w)->write_frame(sample_meta(1), pattern(2), pattern(3), &gt).ok());
        ASSERT_TRUE((*w)->write_frame(sample_meta(2), pattern(4), pattern(5), &empty).ok());
        EXPECT_EQ((*w)->frames_written(), 3u);
        ASSERT_TRUE((*w)->finish().ok());
    }
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_TRUE((*r)->has_ground_truth());
    EXPECT_EQ((*r)->read_ground_truth(0).error().code, Errc::not_found);
    auto gt1 = (*r)->read_ground_truth(1);
    ASSERT_TRUE(gt1.ok()) << gt1.error().message;
    EXPECT_EQ(gt1->size(), 4u);
    auto gt2 = (*r)->read_ground_truth(2);
    ASSERT_TRUE(gt2.ok()) << gt2.error().message;
    EXPECT_TRUE(gt2->empty());
}

TEST(Take, ReadsATakeWithoutFramesCsvGroundTruthOrTakeYml) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "foreign";
    write_foreign_take(dir, 3);
    write_text(dir / "left" / "notes.txt", "ignored");
    write_text(dir / "right" / "._000000.png", "macOS resource fork, ignored");
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->frame_count(), 3u);
    EXPECT_FALSE((*r)->has_metadata());
    EXPECT_FALSE((*r)->has_ground_truth());
    EXPECT_EQ((*r)->fabric().square_mm, 25.0);
    for (size_t i = 0; i < 3; ++i) {
        PairMeta want;
        want.index = i;
        expect_meta_eq((*r)->meta(i), want);
        auto f = (*r)->read_frame(i);
        ASSERT_TRUE(f.ok()) << f.error().message;
        EXPECT_EQ(f->meta.index, i);
        EXPECT_EQ(cv::norm(f->right, pattern(2 * i + 1), cv::NORM_INF), 0);
    }
}

TEST(Take, AcceptsCrlfFramesCsv) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 2, false);
    std::string text = read_text(dir / "frames.csv"), crlf;
    for (char c : text)
        crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
    write_text(dir / "frames.csv", crlf);
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    expect_meta_eq((*r)->meta(1), sample_meta(1));
}

TEST(Take, ReadFrameOutOfRange) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok());
    auto f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_EQ(f.error().code, Errc::invalid_argument);
    EXPECT_FALSE((*r)->read_ground_truth(5).ok());
}

// ---------------------------------------------------------------------------------------------
// Reader refusals: calib.yml, fabric.yml, take.yml

TEST(TakeReader, MissingDirectory) {
    TempDir tmp;
    Error e = open_error(tmp.path() / "nope");
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr("nope"));
}

TEST(TakeReader, MissingCalibYml) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    fs::remove(dir / "calib.yml");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr((dir / "calib.yml").string() + ": no such file"));
}

TEST(TakeReader, EachMissingCalibKeyIsNamed) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    const std::string good = read_text(dir / "calib.yml");
    for (const std::string key :
         {"image_width", "image_height", "M1", "D1", "M2", "D2", "R", "T"}) {
        // Renaming the key removes it and leaves the file otherwise valid.
        std::string text = good;
        const size_t at = text.find("\n" + key + ":");
        ASSERT_NE(at, std::string::npos) << key;
        text.insert(at + 1, "x_");
        write_text(dir / "calib.yml", text);
        Error e = open_error(dir);
        EXPECT_EQ(e.code, Errc::not_found) << key;
        EXPECT_THAT(e.message, HasSubstr("calib.yml: key '" + key + "' is missing"));
    }
}

TEST(TakeReader, WrongMatrixSizeInCalib) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    std::string text = read_text(dir / "calib.yml");
    // Give M2 a fourth column: rows 3, cols 4 and three more values.
    const size_t m2 = text.find("M2:");
    const size_t cols = text.find("cols: 3", m2);
    text.replace(cols, 7, "cols: 4");
    const size_t data_end = text.find(']', m2);
    text.insert(data_end, ", 0., 0., 0.");
    write_text(dir / "calib.yml", text);
    Error e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr("calib.yml: key 'M2' must be a 3x3 matrix, got 3x4"));
}

TEST(TakeReader, NonRotationR) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    StereoCalibration c = sample_calibration();
    // write_calibration refuses a bad R, so write the file with OpenCV directly.
    cv::FileStorage fs((dir / "calib.yml").string(), cv::FileStorage::WRITE);
    fs << "image_width" << kWidth << "image_height" << kHeight << "M1" << cv::Mat(c.M1) << "D1"
       << c.D1 << "M2" << cv::Mat(c.M2) << "D2" << c.D2 << "R" << cv::Mat(2.0 * c.R) << "T"
       << cv::Mat(c.T_mm);
    fs.release();
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message, HasSubstr("calib.yml: key 'R' must be a rotation"));
}

TEST(TakeReader, MalformedYamlSyntax) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    for (const char* file : {"calib.yml", "fabric.yml", "take.yml"}) {
        const std::string good = read_text(dir / file);
        write_text(dir / file, "%YAML:1.0\nsquare_mm: [20\nM1: {: :\n");
        Error e = open_error(dir);
        EXPECT_EQ(e.code, Errc::parse_error) << file;
        EXPECT_THAT(e.message, HasSubstr((dir / file).string() + ": ")) << file;
        write_text(dir / file, good);
    }
    EXPECT_TRUE(TakeReader::open(dir).ok());
}

TEST(TakeReader, FabricYml) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    fs::remove(dir / "fabric.yml");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr("fabric.yml: no such file"));

    for (const std::string v : {"0", "-20", "abc", ".nan", "[20]"}) {
        write_text(dir / "fabric.yml", "%YAML:1.0\nsquare_mm: " + v + "\n");
        e = open_error(dir);
        EXPECT_EQ(e.code, Errc::parse_error) << v;
        EXPECT_THAT(e.message, HasSubstr("fabric.yml: key 'square_mm'")) << v;
    }
    write_text(dir / "fabric.yml", "%YAML:1.0\nsquare_cm: 2\n");
    e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr("fabric.yml: key 'square_mm' is missing"));

    // Extra keys are ignored; an integer is a number.
    write_text(dir / "fabric.yml", "square_mm: 20\nname: \"arm sleeve\"\nrows: 40\n");
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->fabric().square_mm, 20.0);
    EXPECT_EQ((*r)->fabric().around_squares, 0);  // absent: an open fabric

    // A closed sleeve's period: 0 or at least 3 squares around.
    write_text(dir / "fabric.yml", "square_mm: 20\naround_squares: 14\n");
    r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->fabric().around_squares, 14);
    for (const std::string v : {"2", "-1", "1.5", "abc", "40000"}) {
        write_text(dir / "fabric.yml", "square_mm: 20\naround_squares: " + v + "\n");
        e = open_error(dir);
        EXPECT_THAT(e.message, HasSubstr("fabric.yml: key 'around_squares'")) << v;
    }
}

TEST(TakeReader, TakeYmlVersion) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false);
    write_text(dir / "take.yml", "%YAML:1.0\nskincap_take_version: 2\n");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_supported);
    EXPECT_THAT(e.message, HasSubstr("take.yml: key 'skincap_take_version' is 2"));
    write_text(dir / "take.yml", "%YAML:1.0\nskincap_take_version: one\n");
    e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr("take.yml: key 'skincap_take_version' must be an integer"));
    write_text(dir / "take.yml", "%YAML:1.0\nother: 1\n");
    e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr("take.yml: key 'skincap_take_version' is missing"));
    fs::remove(dir / "take.yml");
    EXPECT_TRUE(TakeReader::open(dir).ok());  // absent: version 1
}

// ---------------------------------------------------------------------------------------------
// Reader refusals: frame files

TEST(TakeReader, GapInFrameNumbering) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 3);
    fs::remove(dir / "left" / "000001.png");
    fs::remove(dir / "right" / "000001.png");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000001.png").string() + ": missing"));
    EXPECT_THAT(e.message, HasSubstr("left/000002.png"));
}

TEST(TakeReader, FrameZeroMissing) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 2);
    fs::remove(dir / "left" / "000000.png");
    fs::remove(dir / "right" / "000000.png");
    Error e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000000.png").string() + ": missing"));
    fs::remove(dir / "left" / "000001.png");
    fs::remove(dir / "right" / "000001.png");
    e = open_error(dir);  // no frames at all
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000000.png").string() + ": missing"));
}

TEST(TakeReader, LeftWithoutRight) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 3);
    fs::remove(dir / "right" / "000002.png");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr((dir / "right" / "000002.png").string() +
                                     ": missing (left/000002.png has no pair)"));
}

TEST(TakeReader, RightWithoutLeft) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 3);
    fs::remove(dir / "left" / "000000.png");
    Error e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000000.png").string() + ": missing"));
}

TEST(TakeReader, MissingSideFolder) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 1);
    fs::remove_all(dir / "right");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr((dir / "right").string() + ": missing"));
}

TEST(TakeReader, FrameFileNames) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 1);
    // Seven digits are a frame name (index 1000000): here, a gap after frame 0.
    fs::copy_file(dir / "left" / "000000.png", dir / "left" / "1000000.png");
    fs::copy_file(dir / "right" / "000000.png", dir / "right" / "1000000.png");
    Error e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000001.png").string() + ": missing"));
    EXPECT_THAT(e.message, HasSubstr("left/1000000.png"));
    fs::remove(dir / "left" / "1000000.png");
    fs::remove(dir / "right" / "1000000.png");
    for (const char* bad : {"1.png", "0000001.png", "00000a.png", "000001.left.png"}) {
        write_text(dir / "left" / bad, "x");
        e = open_error(dir);
        EXPECT_EQ(e.code, Errc::parse_error) << bad;
        EXPECT_THAT(e.message,
                    HasSubstr((dir / "left" / bad).string() + ": not a frame file name"));
        fs::remove(dir / "left" / bad);
    }
    EXPECT_TRUE(TakeReader::open(dir).ok());
}

TEST(TakeReader, ImageSizeDiffersFromCalib) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 3, false);
    ASSERT_TRUE(cv::imwrite((dir / "left" / "000001.png").string(), pattern(0, {32, 24})));
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_TRUE((*r)->read_frame(0).ok());
    auto f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_EQ(f.error().code, Errc::parse_error);
    EXPECT_THAT(f.error().message, HasSubstr((dir / "left" / "000001.png").string() +
                                             ": image is 32x24, calib.yml says 64x48"));
}

TEST(TakeReader, UnreadableImage) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 2, false);
    write_text(dir / "left" / "000000.png", "this is not an image at all");
    // A PNG signature followed by garbage: the decoder has to fail, not us guessing.
    write_text(dir / "right" / "000001.png", std::string("\x89PNG\r\n\x1a\n", 8) + "garbage!!");
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto f = (*r)->read_frame(0);
    ASSERT_FALSE(f.ok());
    EXPECT_EQ(f.error().code, Errc::parse_error);
    EXPECT_THAT(f.error().message,
                HasSubstr((dir / "left" / "000000.png").string() + ": not a PNG file"));
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message,
                HasSubstr((dir / "right" / "000001.png").string() + ": cannot be decoded"));
    // Truncated: the first half of a real PNG.
    const std::string png = read_text(tmp.path() / "take" / "left" / "000001.png");
    write_text(dir / "left" / "000001.png", png.substr(0, png.size() / 2));
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr((dir / "left" / "000001.png").string()));
}

TEST(TakeReader, ThreeChannelImageIsRefusedNotConverted) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 2, false);
    cv::Mat bgr;
    cv::merge(std::vector<cv::Mat>{pattern(0), pattern(1), pattern(2)}, bgr);
    ASSERT_TRUE(cv::imwrite((dir / "right" / "000001.png").string(), bgr));
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr((dir / "right" / "000001.png").string() +
                                             ": must be 8-bit single-channel"));
    EXPECT_THAT(f.error().message, HasSubstr("8UC3"));
    // 16-bit grayscale is refused too.
    cv::Mat wide;
    pattern(3).convertTo(wide, CV_16U, 256);
    ASSERT_TRUE(cv::imwrite((dir / "right" / "000001.png").string(), wide));
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr("16UC1"));
}

// ---------------------------------------------------------------------------------------------
// PGM frames (binary netpbm P5)

TEST(TakePgm, RoundTripPixelsIdentical) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 3, true, ImageFormat::pgm);
    EXPECT_THAT(read_text(dir / "take.yml"), HasSubstr("skincap_take_version: 1"));
    EXPECT_THAT(read_text(dir / "take.yml"), HasSubstr("image_format: pgm"));
    for (const char* side : {"left", "right"}) {
        EXPECT_TRUE(fs::is_regular_file(dir / side / "000002.pgm")) << side;
        EXPECT_FALSE(fs::exists(dir / side / "000000.png")) << side;
    }
    // Binary P5, maxval 255, no compression: the header and the pixels, nothing else.
    const std::string bytes = read_text(dir / "left" / "000001.pgm");
    const std::string header =
        "P5\n" + std::to_string(kWidth) + " " + std::to_string(kHeight) + "\n255\n";
    ASSERT_EQ(bytes.size(), header.size() + size_t{kWidth} * kHeight);
    EXPECT_EQ(bytes.substr(0, header.size()), header);

    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->image_format(), ImageFormat::pgm);
    EXPECT_EQ((*r)->frame_count(), 3u);
    EXPECT_TRUE((*r)->has_metadata());
    for (size_t i = 0; i < 3; ++i) {
        expect_meta_eq((*r)->meta(i), sample_meta(i));
        auto f = (*r)->read_frame(i);
        ASSERT_TRUE(f.ok()) << f.error().message;
        ASSERT_EQ(f->left.type(), CV_8UC1);
        ASSERT_EQ(f->right.type(), CV_8UC1);
        EXPECT_EQ(cv::norm(f->left, pattern(2 * i), cv::NORM_INF), 0);
        EXPECT_EQ(cv::norm(f->right, pattern(2 * i + 1), cv::NORM_INF), 0);
        EXPECT_TRUE((*r)->read_ground_truth(i).ok());
    }
    // Extreme values survive too (0 and 255 in every byte position the pattern misses).
    const fs::path dir2 = tmp.path() / "extremes";
    cv::Mat black(kHeight, kWidth, CV_8UC1, cv::Scalar(0)),
        white(kHeight, kWidth, CV_8UC1, cv::Scalar(255));
    TakeWriterOptions options;
    options.format = ImageFormat::pgm;
    auto w = TakeWriter::create(dir2, sample_calibration(), sample_fabric(), options);
    ASSERT_TRUE(w.ok()) << w.error().message;
    ASSERT_TRUE((*w)->write_frame(sample_meta(0), black, white).ok());
    ASSERT_TRUE((*w)->finish().ok());
    auto r2 = TakeReader::open(dir2);
    ASSERT_TRUE(r2.ok()) << r2.error().message;
    auto f = (*r2)->read_frame(0);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(cv::norm(f->left, black, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(f->right, white, cv::NORM_INF), 0);
}

TEST(TakePgm, FormatDetectedFromTheFiles) {
    TempDir tmp;
    // PNG by default; the writer says so in take.yml.
    const fs::path png = tmp.path() / "png";
    write_take(png, 1, false);
    EXPECT_THAT(read_text(png / "take.yml"), HasSubstr("image_format: png"));
    auto r = TakeReader::open(png);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->image_format(), ImageFormat::png);
    // A take.yml from before image_format existed: png, as before.
    write_text(png / "take.yml", "%YAML:1.0\nskincap_take_version: 1\n");
    r = TakeReader::open(png);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->image_format(), ImageFormat::png);

    // Foreign takes, no take.yml: the files tell.
    for (const char* ext : {"png", "pgm"}) {
        const fs::path dir = tmp.path() / (std::string("foreign_") + ext);
        write_foreign_take(dir, 2, ext);
        write_text(dir / "left" / "notes.txt", "ignored");
        write_text(dir / "right" / "._000000.pgm", "macOS resource fork, ignored");
        auto f = TakeReader::open(dir);
        ASSERT_TRUE(f.ok()) << f.error().message;
        EXPECT_EQ((*f)->image_format(),
                  std::string(ext) == "pgm" ? ImageFormat::pgm : ImageFormat::png);
        EXPECT_EQ((*f)->frame_count(), 2u);
        auto frame = (*f)->read_frame(1);
        ASSERT_TRUE(frame.ok()) << frame.error().message;
        EXPECT_EQ(cv::norm(frame->right, pattern(3), cv::NORM_INF), 0) << ext;
    }
    // take.yml stating pgm agrees with PGM files.
    const fs::path pgm = tmp.path() / "foreign_pgm";
    write_text(pgm / "take.yml", "skincap_take_version: 1\nimage_format: pgm\n");
    r = TakeReader::open(pgm);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->image_format(), ImageFormat::pgm);
}

TEST(TakePgm, MixedFolderIsRefusedNamingAFileOfEach) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 3);
    const fs::path pgm_file = dir / "right" / "000001.pgm";
    ASSERT_TRUE(cv::imwrite(pgm_file.string(), pattern(3)));
    fs::remove(dir / "right" / "000001.png");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message, HasSubstr(pgm_file.string() + ": a PGM frame in a take of PNG frames (" +
                                     (dir / "left" / "000000.png").string() + ")"));
    // Both formats of one index in one folder: mixed too (not a duplicate to pick from).
    ASSERT_TRUE(cv::imwrite((dir / "right" / "000001.png").string(), pattern(3)));
    e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr(pgm_file.string() + ": a PGM frame"));
    // All of left/ in PGM, all of right/ in PNG.
    const fs::path split = tmp.path() / "split";
    write_foreign_take(split, 2, "pgm");
    fs::remove_all(split / "right");
    fs::create_directories(split / "right");
    for (int i = 0; i < 2; ++i) {
        ASSERT_TRUE(cv::imwrite((split / "right" / ("00000" + std::to_string(i) + ".png")).string(),
                                pattern(2 * i + 1)));
    }
    e = open_error(split);
    EXPECT_THAT(e.message, HasSubstr((split / "right" / "000000.png").string() +
                                     ": a PNG frame in a take of PGM frames (" +
                                     (split / "left" / "000000.pgm").string() + ")"));
}

TEST(TakePgm, TakeYmlContradictingTheFilesIsRefused) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 2, false, ImageFormat::pgm);
    write_text(dir / "take.yml", "%YAML:1.0\nskincap_take_version: 1\nimage_format: png\n");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message,
                HasSubstr((dir / "left" / "000000.pgm").string() + ": a PGM frame, but " +
                          (dir / "take.yml").string() + " says image_format: png"));
    // The other way round.
    const fs::path png = tmp.path() / "png";
    write_take(png, 1, false);
    write_text(png / "take.yml", "skincap_take_version: 1\nimage_format: pgm\n");
    e = open_error(png);
    EXPECT_THAT(e.message,
                HasSubstr((png / "left" / "000000.png").string() + ": a PNG frame, but " +
                          (png / "take.yml").string() + " says image_format: pgm"));
    // An unknown value is the key's error.
    for (const std::string v : {"jpeg", "PGM", "1", "[pgm]"}) {
        write_text(dir / "take.yml", "skincap_take_version: 1\nimage_format: " + v + "\n");
        e = open_error(dir);
        EXPECT_EQ(e.code, Errc::parse_error) << v;
        EXPECT_THAT(e.message, HasSubstr("take.yml: key 'image_format' must be png or pgm")) << v;
    }
    // take.yml's format names the missing frame 0 of an empty take.
    write_text(dir / "take.yml", "skincap_take_version: 1\nimage_format: pgm\n");
    for (const char* side : {"left", "right"}) {
        for (const char* f : {"000000.pgm", "000001.pgm"})
            fs::remove(dir / side / f);
    }
    e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000000.pgm").string() + ": missing"));
}

TEST(TakePgm, NumberingAndPairingRulesApply) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_foreign_take(dir, 3, "pgm");
    fs::remove(dir / "right" / "000002.pgm");
    Error e = open_error(dir);
    EXPECT_EQ(e.code, Errc::not_found);
    EXPECT_THAT(e.message, HasSubstr((dir / "right" / "000002.pgm").string() +
                                     ": missing (left/000002.pgm has no pair)"));
    fs::remove(dir / "left" / "000002.pgm");
    fs::remove(dir / "left" / "000001.pgm");
    fs::remove(dir / "right" / "000001.pgm");
    fs::copy_file(dir / "left" / "000000.pgm", dir / "left" / "1000000.pgm");
    fs::copy_file(dir / "right" / "000000.pgm", dir / "right" / "1000000.pgm");
    e = open_error(dir);
    EXPECT_THAT(e.message, HasSubstr((dir / "left" / "000001.pgm").string() + ": missing"));
    EXPECT_THAT(e.message, HasSubstr("left/1000000.pgm"));
    fs::remove(dir / "left" / "1000000.pgm");
    fs::remove(dir / "right" / "1000000.pgm");
    for (const char* bad : {"1.pgm", "0000001.pgm", "00000a.pgm", "000001.left.pgm"}) {
        write_text(dir / "left" / bad, "x");
        e = open_error(dir);
        EXPECT_EQ(e.code, Errc::parse_error) << bad;
        EXPECT_THAT(e.message, HasSubstr((dir / "left" / bad).string() +
                                         ": not a frame file name (the pair index in 6 digits, "
                                         "e.g. 000042.pgm"));
        fs::remove(dir / "left" / bad);
    }
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->frame_count(), 1u);
    EXPECT_EQ((*r)->image_format(), ImageFormat::pgm);
}

// A hand-written P5 file: `header` then the pixels of `img`.
void write_pgm(const fs::path& file, const std::string& header, const cv::Mat& img) {
    write_text(file, header + std::string(reinterpret_cast<const char*>(img.data), img.total()));
}

TEST(TakePgm, ReadsAnyValidHeaderLayout) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false, ImageFormat::pgm);
    // Comments, other whitespace, CRLF: netpbm's header grammar, as other writers may use it.
    write_pgm(dir / "left" / "000000.pgm", "P5 # written by hand\n64\t48\r\n# maxval next\n255\r",
              pattern(7));
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto f = (*r)->read_frame(0);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->left.type(), CV_8UC1);
    EXPECT_EQ(cv::norm(f->left, pattern(7), cv::NORM_INF), 0);
}

TEST(TakePgm, SixteenBitOrOtherMaxvalIsRefusedNotConverted) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 2, false, ImageFormat::pgm);
    const fs::path file = dir / "right" / "000001.pgm";
    // 16-bit, as OpenCV writes it: maxval 65535.
    cv::Mat wide;
    pattern(3).convertTo(wide, CV_16U, 256);
    ASSERT_TRUE(cv::imwrite(file.string(), wide));
    ASSERT_THAT(read_text(file), HasSubstr("65535"));
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_TRUE((*r)->read_frame(0).ok());
    auto f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_EQ(f.error().code, Errc::parse_error);
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": maxval 65535, a take's frames are "
                                                             "8-bit with maxval 255"));
    // 8-bit but maxval 100: OpenCV would read it unscaled; refused.
    write_pgm(file, "P5\n64 48\n100\n", pattern(3) / 3);
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": maxval 100"));
    // Plain (ASCII) PGM and colour PPM are other netpbm types.
    write_text(file, "P2\n64 48\n255\n0 0 0\n");
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": netpbm type P2"));
    cv::Mat bgr;
    cv::merge(std::vector<cv::Mat>{pattern(0), pattern(1), pattern(2)}, bgr);
    ASSERT_TRUE(cv::imwrite((dir / "right" / "x.ppm").string(), bgr));
    fs::rename(dir / "right" / "x.ppm", file);
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": netpbm type P6"));
    // A PNG named .pgm.
    ASSERT_TRUE(cv::imwrite((dir / "right" / "x.png").string(), pattern(3)));
    fs::rename(dir / "right" / "x.png", file);
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": not a PGM file (no P5 signature)"));
}

TEST(TakePgm, TruncatedOrMalformedFileIsRefusedNamingIt) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 2, false, ImageFormat::pgm);
    const fs::path file = dir / "left" / "000001.pgm";
    const std::string good = read_text(file);
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    // Cut short in the pixels, as after a power loss.
    write_text(file, good.substr(0, good.size() / 2));
    auto f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_EQ(f.error().code, Errc::parse_error);
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": truncated: "));
    EXPECT_THAT(f.error().message, HasSubstr("64x48 needs 3072"));
    // Cut short in the header, and empty.
    for (const std::string& cut : {std::string("P5\n64 4"), std::string("P5\n64 48\n255"),
                                   std::string("P5"), std::string()}) {
        write_text(file, cut);
        f = (*r)->read_frame(1);
        ASSERT_FALSE(f.ok()) << cut;
        EXPECT_EQ(f.error().code, Errc::parse_error) << cut;
        EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": ")) << cut;
    }
    // Malformed headers.
    const struct {
        std::string header, want;
    } cases[] = {
        {"P5\n64 -48\n255\n", "PGM header: the height is not a decimal number"},
        {"P5\n0 48\n255\n", "PGM header: image is 0x48"},
        {"P5\n99999 48\n255\n", "PGM header: the width is over 65535"},
        {"P5\n64 48\n255x", "PGM header: no whitespace after the maxval"},
        {"P564 48\n255\n", "PGM header: no whitespace before the width"},
        {"P5\n64 48\n0\n", "PGM header: maxval 0"},
    };
    for (const auto& c : cases) {
        write_pgm(file, c.header, pattern(0));
        f = (*r)->read_frame(1);
        ASSERT_FALSE(f.ok()) << c.header;
        EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": " + c.want)) << c.header;
    }
    // Bytes after the image: a second image or junk, refused rather than ignored.
    write_text(file, good + "\n");
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message, HasSubstr(file.string() + ": 1 bytes after the image"));
    // The wrong size is the size error, as for PNG.
    write_pgm(file, "P5\n32 24\n255\n", pattern(0, {32, 24}));
    f = (*r)->read_frame(1);
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.error().message,
                HasSubstr(file.string() + ": image is 32x24, calib.yml says 64x48"));
    write_text(file, good);
    EXPECT_TRUE((*r)->read_frame(1).ok());
}

TEST(TakePgm, CutShortTakeIsReadable) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    {
        TakeWriterOptions options;
        options.format = ImageFormat::pgm;
        auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric(), options);
        ASSERT_TRUE(w.ok()) << w.error().message;
        ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
        ASSERT_TRUE((*w)->write_frame(sample_meta(1), pattern(2), pattern(3)).ok());
    }
    auto r = TakeReader::open(tmp.path() / "take.partial");
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->image_format(), ImageFormat::pgm);
    EXPECT_EQ((*r)->frame_count(), 2u);
    EXPECT_TRUE((*r)->read_frame(1).ok());
}

TEST(TakePgm, WriterRefusesAnUnknownFormat) {
    TempDir tmp;
    TakeWriterOptions options;
    options.format = static_cast<ImageFormat>(7);
    auto w =
        TakeWriter::create(tmp.path() / "take", sample_calibration(), sample_fabric(), options);
    ASSERT_FALSE(w.ok());
    EXPECT_EQ(w.error().code, Errc::invalid_argument);
    EXPECT_FALSE(fs::exists(tmp.path() / "take.partial"));
}

#if defined(SKINCAP_PNMFILE) && defined(SKINCAP_PAMTOPNM)
// A real netpbm reader from Debian (package netpbm, see tests/core/CMakeLists.txt): pnmfile sees a
// raw (binary) PGM of the right size and maxval, pamtopnm -plain gives back the same pixels.
TEST(TakePgm, ReadByNetpbm) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    write_take(dir, 1, false, ImageFormat::pgm);
    const fs::path file = dir / "right" / "000000.pgm", info = tmp.path() / "info.txt",
                   plain = tmp.path() / "plain.pgm";
    std::string cmd = std::string(SKINCAP_PNMFILE) + " " + file.string() + " > " + info.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    EXPECT_THAT(read_text(info), HasSubstr("PGM raw, 64 by 48  maxval 255"));
    cmd = std::string(SKINCAP_PAMTOPNM) + " -plain " + file.string() + " > " + plain.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::istringstream in(read_text(plain));
    std::string magic;
    int w = 0, h = 0, maxval = 0;
    in >> magic >> w >> h >> maxval;
    ASSERT_EQ(magic, "P2");
    ASSERT_EQ(w, kWidth);
    ASSERT_EQ(h, kHeight);
    ASSERT_EQ(maxval, 255);
    const cv::Mat want = pattern(1);
    int mismatches = 0;
    for (int y = 0; y < kHeight; ++y) {
        for (int x = 0; x < kWidth; ++x) {
            int v = -1;
            in >> v;
            mismatches += v != want.at<uint8_t>(y, x);
        }
    }
    EXPECT_EQ(mismatches, 0);
    EXPECT_TRUE(in.good());
}
#endif

// ---------------------------------------------------------------------------------------------
// Reader refusals: frames.csv and gt/

class FramesCsv : public ::testing::Test {
  protected:
    void SetUp() override {
        dir_ = tmp_.path() / "take";
        write_take(dir_, 3, true);
        good_ = read_text(dir_ / "frames.csv");
    }
    // Replaces line `line` (1-based) of frames.csv and opens the take.
    Error with_line(size_t line, const std::string& text) {
        std::vector<std::string> lines;
        std::istringstream in(good_);
        for (std::string l; std::getline(in, l);)
            lines.push_back(l);
        lines.at(line - 1) = text;
        std::string out;
        for (const auto& l : lines)
            out += l + "\n";
        write_text(dir_ / "frames.csv", out);
        return open_error(dir_);
    }
    std::string csv() const { return (dir_ / "frames.csv").string(); }

    TempDir tmp_;
    fs::path dir_;
    std::string good_;
};

TEST_F(FramesCsv, WrongHeader) {
    Error e = with_line(1, "index,trigger_seq,trigger_ns");
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message, HasSubstr(csv() + ":1: header must be 'index,trigger_seq,"));
}

TEST_F(FramesCsv, NonIntegerField) {
    Error e = with_line(3, "1,1001,16.5,0,0,0,0,0");
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message,
                HasSubstr(csv() + ":3: column 3 'trigger_ns': '16.5' is not an integer"));
    e = with_line(2, "0,-1,0,0,0,0,0,0");
    EXPECT_THAT(e.message, HasSubstr(csv() + ":2: column 2 'trigger_seq': '-1'"));
    e = with_line(2, "0,0,0,0,0,0,0,4294967296");
    EXPECT_THAT(e.message, HasSubstr(csv() + ":2: column 8 'exposure_us': '4294967296' is out"));
    e = with_line(2, "0,0,0,0,0,0, 1,0");
    EXPECT_THAT(e.message, HasSubstr(csv() + ":2: column 7 'right_seq'"));
    e = with_line(4, "2,0,0,0,0,0,0,");
    EXPECT_THAT(e.message, HasSubstr(csv() + ":4: column 8 'exposure_us': '' is not"));
}

TEST_F(FramesCsv, WrongColumnCount) {
    Error e = with_line(2, "0,0,0,0,0,0,0");
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message, HasSubstr(csv() + ":2: 7 fields, expected 8"));
    e = with_line(3, "1,0,0,0,0,0,0,0,0");
    EXPECT_THAT(e.message, HasSubstr(csv() + ":3: more than 8 fields, expected 8"));
    e = with_line(3, "");
    EXPECT_THAT(e.message, HasSubstr(csv() + ":3: blank line"));
}

TEST_F(FramesCsv, IndexMismatch) {
    Error e = with_line(3, "2,0,0,0,0,0,0,0");
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_THAT(e.message,
                HasSubstr(csv() + ":3: column 1 'index': 2 does not match the row order"));
}

TEST_F(FramesCsv, RowCountMustMatchTheFrames) {
    write_text(dir_ / "frames.csv", good_.substr(0, good_.rfind('\n', good_.size() - 2) + 1));
    Error e = open_error(dir_);
    EXPECT_THAT(e.message, HasSubstr(csv() + ": 2 rows, but the take has 3 frames"));
    write_text(dir_ / "frames.csv", good_ + "3,0,0,0,0,0,0,0\n");
    e = open_error(dir_);
    EXPECT_THAT(e.message, HasSubstr(csv() + ":5: a row for frame 3, but the take has 3 frames"));
    write_text(dir_ / "frames.csv", "");
    e = open_error(dir_);
    EXPECT_THAT(e.message, HasSubstr(csv() + ":1: empty file"));
}

TEST_F(FramesCsv, BadGroundTruthCsv) {
    const fs::path gt = dir_ / "gt" / "000001.csv";
    const std::string name = gt.string();
    auto r = TakeReader::open(dir_);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const struct {
        std::string text, want;
    } cases[] = {
        {"u,v,x,y,z,vis_left\n",
         name + ":1: header must be 'u,v,x,y,z,vis_left,vis_right,angle_left_deg,angle_right_deg,"
                "seen_left,seen_right' (or, in a take written before the viewing angles, "
                "'u,v,x,y,z,vis_left,vis_right')"},
        {"u,v,x,y,z,vis_left,vis_right,angle_left_deg,angle_right_deg,seen_left,seen_right\n"
         "0,0,1,2,3,1,0,12.5,190,1,1\n",
         name + ":2: column 9 'angle_right_deg': viewing angle must be in [0, 180] deg"},
        {"u,v,x,y,z,vis_left,vis_right,angle_left_deg,angle_right_deg,seen_left,seen_right\n"
         "0,0,1,2,3,1,0,12.5,19,1,3\n",
         name + ":2: column 11 'seen_right': '3' must be 0 or 1"},
        {"u,v,x,y,z,vis_left,vis_right,angle_left_deg,angle_right_deg,seen_left,seen_right\n"
         "0,0,1,2,3,1,0,12.5,19,1\n",
         name + ":2: 10 fields, expected 11"},
        {"u,v,x,y,z,vis_left,vis_right\n0,0,1,2,3,1\n", name + ":2: 6 fields, expected 7"},
        {"u,v,x,y,z,vis_left,vis_right\n0,0,1,2,3,1,0\n0,1,1,2,abc,1,0\n",
         name + ":3: column 5 'z': 'abc' is not a finite decimal number"},
        {"u,v,x,y,z,vis_left,vis_right\n0,0,1,nan,3,1,0\n", name + ":2: column 4 'y': 'nan'"},
        {"u,v,x,y,z,vis_left,vis_right\n0,0,1,2,3,2,0\n",
         name + ":2: column 6 'vis_left': '2' must be 0 or 1"},
        {"u,v,x,y,z,vis_left,vis_right\n0.5,0,1,2,3,1,0\n",
         name + ":2: column 1 'u': '0.5' is not an integer"},
        {"u,v,x,y,z,vis_left,vis_right\n0,3000000000,1,2,3,1,0\n",
         name + ":2: column 2 'v': '3000000000' is out of range"},
        {"u,v,x,y,z,vis_left,vis_right\n0,0,+1,2,3,1,0\n", name + ":2: column 3 'x'"},
    };
    for (const auto& c : cases) {
        write_text(gt, c.text);
        auto g = (*r)->read_ground_truth(1);
        ASSERT_FALSE(g.ok()) << c.text;
        EXPECT_EQ(g.error().code, Errc::parse_error);
        EXPECT_THAT(g.error().message, HasSubstr(c.want));
    }
    // Decimal forms other than the writer's shortest one are read too.
    write_text(gt, "u,v,x,y,z,vis_left,vis_right\r\n-3,4,1.500000,-2e3,.25,0,1");
    auto g = (*r)->read_ground_truth(1);
    ASSERT_TRUE(g.ok()) << g.error().message;
    ASSERT_EQ(g->size(), 1u);
    EXPECT_EQ((*g)[0].pos_mm, cv::Point3d(1.5, -2000, 0.25));
    EXPECT_EQ((*g)[0].u, -3);
    EXPECT_FALSE((*g)[0].vis_left);
    EXPECT_TRUE((*g)[0].vis_right);
    // A take from before the viewing angles: seen as vis_*, the angles unknown.
    EXPECT_FALSE((*g)[0].seen[0]);
    EXPECT_TRUE((*g)[0].seen[1]);
    EXPECT_TRUE(std::isnan((*g)[0].angle_deg[0]));
    EXPECT_TRUE(std::isnan((*g)[0].angle_deg[1]));
}

// ---------------------------------------------------------------------------------------------
// Writer

TEST(TakeWriter, RefusesAnExistingDirectory) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    fs::create_directories(dir);
    write_text(dir / "keep.txt", "mine");
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
    ASSERT_FALSE(w.ok());
    EXPECT_EQ(w.error().code, Errc::invalid_argument);
    EXPECT_THAT(w.error().message, HasSubstr(dir.string() + ": already exists"));
    EXPECT_EQ(read_text(dir / "keep.txt"), "mine");
    EXPECT_FALSE(fs::exists(tmp.path() / "take.partial"));
    // A trailing slash names the same directory.
    w = TakeWriter::create(dir.string() + "/", sample_calibration(), sample_fabric());
    ASSERT_FALSE(w.ok());
    EXPECT_THAT(w.error().message, HasSubstr("already exists"));
}

TEST(TakeWriter, RefusesAnExistingPartialDirectory) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    fs::create_directories(tmp.path() / "take.partial");
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
    ASSERT_FALSE(w.ok());
    EXPECT_THAT(w.error().message, HasSubstr("take.partial: already exists"));
}

TEST(TakeWriter, RefusesInvalidCalibrationOrFabricBeforeCreatingAnything) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    StereoCalibration c = sample_calibration();
    c.image_size = cv::Size(0, 48);
    auto w = TakeWriter::create(dir, c, sample_fabric());
    ASSERT_FALSE(w.ok());
    EXPECT_EQ(w.error().code, Errc::invalid_argument);
    EXPECT_THAT(w.error().message, HasSubstr("calib.yml: key 'image_width'"));
    FabricInfo f;
    f.square_mm = 0;
    w = TakeWriter::create(dir, sample_calibration(), f);
    ASSERT_FALSE(w.ok());
    EXPECT_THAT(w.error().message, HasSubstr("fabric.yml: key 'square_mm'"));
    f = sample_fabric();
    f.around_squares = 2;
    w = TakeWriter::create(dir, sample_calibration(), f);
    ASSERT_FALSE(w.ok());
    EXPECT_THAT(w.error().message, HasSubstr("fabric.yml: key 'around_squares'"));
    EXPECT_FALSE(fs::exists(tmp.path() / "take.partial"));
}

TEST(TakeWriter, WritesAClosedSleevesPeriod) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    FabricInfo f = sample_fabric();
    f.around_squares = 15;
    auto w = TakeWriter::create(dir, sample_calibration(), f);
    ASSERT_TRUE(w.ok()) << w.error().message;
    ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
    ASSERT_TRUE((*w)->finish().ok());
    auto r = TakeReader::open(dir);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->fabric().around_squares, 15);
    EXPECT_EQ((*r)->fabric().square_mm, f.square_mm);
}

TEST(TakeWriter, CreatesMissingParentDirectories) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "a" / "b" / "take";
    write_take(dir, 1, false);
    EXPECT_TRUE(TakeReader::open(dir).ok());
}

TEST(TakeWriter, RefusesOutOfOrderFrames) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
    ASSERT_TRUE(w.ok()) << w.error().message;
    Status s = (*w)->write_frame(sample_meta(1), pattern(0), pattern(1));
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.error().code, Errc::invalid_argument);
    EXPECT_THAT(s.error().message, HasSubstr("frame index 1 out of order, expected 0"));
    ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
    s = (*w)->write_frame(sample_meta(2), pattern(0), pattern(1));
    EXPECT_THAT(s.error().message, HasSubstr("frame index 2 out of order, expected 1"));
    s = (*w)->write_frame(sample_meta(0), pattern(0), pattern(1));
    EXPECT_THAT(s.error().message, HasSubstr("frame index 0 out of order, expected 1"));
    EXPECT_EQ((*w)->frames_written(), 1u);
    EXPECT_FALSE(fs::exists(tmp.path() / "take.partial" / "left" / "000002.png"));
}

TEST(TakeWriter, RefusesWrongImageSizeOrType) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
    ASSERT_TRUE(w.ok()) << w.error().message;
    Status s = (*w)->write_frame(sample_meta(0), pattern(0), pattern(1, {65, 48}));
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.error().code, Errc::invalid_argument);
    EXPECT_THAT(s.error().message, HasSubstr("right image is 65x48, calib.yml says 64x48"));
    cv::Mat bgr(kHeight, kWidth, CV_8UC3, cv::Scalar(1, 2, 3));
    s = (*w)->write_frame(sample_meta(0), bgr, pattern(1));
    EXPECT_THAT(s.error().message, HasSubstr("left image must be 8-bit single-channel"));
    s = (*w)->write_frame(sample_meta(0), cv::Mat(), pattern(1));
    EXPECT_THAT(s.error().message, HasSubstr("left image must be"));
    EXPECT_EQ((*w)->frames_written(), 0u);
    EXPECT_FALSE(fs::exists(tmp.path() / "take.partial" / "left" / "000000.png"));
    // The take goes on after a refused frame.
    ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
    ASSERT_TRUE((*w)->finish().ok());
}

TEST(TakeWriter, RefusesNonFiniteGroundTruth) {
    TempDir tmp;
    auto w = TakeWriter::create(tmp.path() / "take", sample_calibration(), sample_fabric());
    ASSERT_TRUE(w.ok());
    auto gt = sample_gt(0);
    gt[2].pos_mm.y = std::numeric_limits<double>::infinity();
    Status s = (*w)->write_frame(sample_meta(0), pattern(0), pattern(1), &gt);
    ASSERT_FALSE(s.ok());
    EXPECT_THAT(s.error().message, HasSubstr("non-finite"));
}

TEST(TakeWriter, DestructionWithoutFinishLeavesThePartialTake) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    {
        auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
        ASSERT_TRUE(w.ok()) << w.error().message;
        ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
        ASSERT_TRUE((*w)->write_frame(sample_meta(1), pattern(2), pattern(3)).ok());
    }
    EXPECT_FALSE(fs::exists(dir));
    const fs::path partial = tmp.path() / "take.partial";
    ASSERT_TRUE(fs::is_directory(partial));
    // What was written is whole: the partial folder reads as a take of two frames.
    auto r = TakeReader::open(partial);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ((*r)->frame_count(), 2u);
    expect_meta_eq((*r)->meta(1), sample_meta(1));
    EXPECT_TRUE((*r)->read_frame(1).ok());
    // And a new writer does not overwrite it.
    EXPECT_FALSE(TakeWriter::create(dir, sample_calibration(), sample_fabric()).ok());
}

TEST(TakeWriter, FinishRules) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
    ASSERT_TRUE(w.ok()) << w.error().message;
    Status s = (*w)->finish();
    ASSERT_FALSE(s.ok());  // no frame 0
    EXPECT_THAT(s.error().message, HasSubstr("no frames written"));
    EXPECT_FALSE(fs::exists(dir));
    ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
    ASSERT_TRUE((*w)->finish().ok());
    EXPECT_TRUE(fs::is_directory(dir));
    s = (*w)->write_frame(sample_meta(1), pattern(0), pattern(1));
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.error().code, Errc::unavailable);
    EXPECT_FALSE((*w)->finish().ok());
}

TEST(TakeWriter, FinishRefusesADirectoryCreatedMeanwhile) {
    TempDir tmp;
    const fs::path dir = tmp.path() / "take";
    auto w = TakeWriter::create(dir, sample_calibration(), sample_fabric());
    ASSERT_TRUE(w.ok()) << w.error().message;
    ASSERT_TRUE((*w)->write_frame(sample_meta(0), pattern(0), pattern(1)).ok());
    fs::create_directories(dir);  // empty: rename(2) would silently replace it
    Status s = (*w)->finish();
    ASSERT_FALSE(s.ok());
    EXPECT_THAT(s.error().message, HasSubstr(dir.string() + ": already exists"));
    EXPECT_TRUE(fs::is_directory(tmp.path() / "take.partial"));
    fs::remove(dir);
    EXPECT_TRUE((*w)->finish().ok());  // retried once the name is free
    EXPECT_TRUE(TakeReader::open(dir).ok());
}

}  // namespace
}  // namespace skincap::core
