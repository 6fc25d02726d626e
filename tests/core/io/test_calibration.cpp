// SPDX-License-Identifier: Apache-2.0
// calib.yml (read_calibration, write_calibration) and project_points.
#include "skincap/core/base/calibration.hpp"
#include "skincap/core/io/calibration_file.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "../temp_dir.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

namespace skincap::core {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A fresh directory per test, named after this suite.
class TempDir : public skincap::test::TempDir {
  public:
    TempDir() : skincap::test::TempDir("skincap_calib") {}
};

StereoCalibration sample_calibration() {
    StereoCalibration c;
    c.image_size = cv::Size(64, 48);
    c.M1 = cv::Matx33d(80, 0, 31.5, 0, 81, 23.5, 0, 0, 1);
    c.M2 = cv::Matx33d(79, 0, 32.5, 0, 80, 24.5, 0, 0, 1);
    c.D1 = (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0.001, -0.002, 0.0001);
    c.D2 = (cv::Mat_<double>(1, 8) << 0.05, -0.01, 0, 0, 0.001, 0.02, 0, 0);
    cv::Matx33d r;
    cv::Rodrigues(cv::Vec3d(0.01, -0.12, 0.02), r);
    c.R = r;
    c.T_mm = cv::Vec3d(-120.25, 0.5, 1.0 / 3.0);
    return c;
}

void write_text(const fs::path& file, const std::string& text) {
    std::ofstream out(file, std::ios::binary);
    out << text;
}

std::string read_text(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// One !!opencv-matrix entry, as OpenCV writes it.
std::string matrix_yaml(const std::string& key, int rows, int cols,
                        const std::vector<double>& values) {
    std::ostringstream out;
    out.precision(17);
    out << key << ": !!opencv-matrix\n   rows: " << rows << "\n   cols: " << cols
        << "\n   dt: d\n   data: [ ";
    for (size_t i = 0; i < values.size(); ++i)
        out << (i ? ", " : "") << values[i];
    out << " ]\n";
    return out.str();
}

// The entries of a valid calib.yml, by key, in the file's order.
const std::vector<std::string> kKeys = {"image_width", "image_height", "M1", "D1",
                                        "M2",          "D2",           "R",  "T"};

std::map<std::string, std::string> valid_entries() {
    return {
        {"image_width", "image_width: 64\n"},
        {"image_height", "image_height: 48\n"},
        {"M1", matrix_yaml("M1", 3, 3, {80, 0, 32, 0, 80, 24, 0, 0, 1})},
        {"D1", matrix_yaml("D1", 1, 5, {0, 0, 0, 0, 0})},
        {"M2", matrix_yaml("M2", 3, 3, {80, 0, 32, 0, 80, 24, 0, 0, 1})},
        {"D2", matrix_yaml("D2", 1, 5, {0, 0, 0, 0, 0})},
        {"R", matrix_yaml("R", 3, 3, {1, 0, 0, 0, 1, 0, 0, 0, 1})},
        {"T", matrix_yaml("T", 3, 1, {-100, 0, 0})},
    };
}

std::string calib_text(const std::map<std::string, std::string>& entries) {
    std::string text = "%YAML:1.0\n---\n";
    for (const std::string& key : kKeys) {
        auto it = entries.find(key);
        if (it != entries.end())
            text += it->second;
    }
    return text;
}

// Writes `entries` as calib.yml and reads it back.
Result<StereoCalibration> read_entries(const TempDir& tmp,
                                       const std::map<std::string, std::string>& entries) {
    const fs::path file = tmp.path() / "calib.yml";
    write_text(file, calib_text(entries));
    return read_calibration(file);
}

void expect_same(const StereoCalibration& a, const StereoCalibration& b) {
    EXPECT_EQ(a.image_size, b.image_size);
    EXPECT_EQ(a.M1, b.M1);
    EXPECT_EQ(a.M2, b.M2);
    EXPECT_EQ(a.R, b.R);
    EXPECT_EQ(a.T_mm, b.T_mm);
    ASSERT_EQ(a.D1.size(), b.D1.size());
    ASSERT_EQ(a.D2.size(), b.D2.size());
    EXPECT_EQ(cv::norm(a.D1, b.D1, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(a.D2, b.D2, cv::NORM_INF), 0);
}

TEST(Calibration, WriteReadRoundTripIsExact) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    const StereoCalibration c = sample_calibration();
    ASSERT_TRUE(write_calibration(file, c).ok());
    EXPECT_FALSE(fs::exists(tmp.path() / "calib.yml.tmp"));
    Result<StereoCalibration> back = read_calibration(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    expect_same(*back, c);
    EXPECT_EQ(back->D1.type(), CV_64F);
    EXPECT_EQ(back->D1.rows, 1);
    EXPECT_EQ(back->D2.cols, 8);
    EXPECT_THAT(read_text(file), HasSubstr("!!opencv-matrix"));
}

TEST(Calibration, WriteReplacesAnExistingFile) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    write_text(file, "old");
    ASSERT_TRUE(write_calibration(file, sample_calibration()).ok());
    Result<StereoCalibration> back = read_calibration(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_EQ(back->image_size, cv::Size(64, 48));
}

TEST(Calibration, WriteRefusesAnInvalidCalibrationAndLeavesNoFile) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    StereoCalibration c = sample_calibration();
    c.R = cv::Matx33d(1, 0, 0, 0, 1, 0, 0, 0, -1);  // a reflection
    Status s = write_calibration(file, c);
    ASSERT_FALSE(s.ok());
    EXPECT_THAT(s.error().message, HasSubstr("key 'R'"));
    EXPECT_FALSE(fs::exists(file));
    c = sample_calibration();
    c.D1 = cv::Mat::zeros(1, 3, CV_64F);
    s = write_calibration(file, c);
    ASSERT_FALSE(s.ok());
    EXPECT_THAT(s.error().message, HasSubstr("key 'D1'"));
}

TEST(Calibration, ExtraKeysAreIgnored) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    ASSERT_TRUE(write_calibration(file, sample_calibration()).ok());
    std::string text = read_text(file);
    text += matrix_yaml("R1", 3, 3, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    text += matrix_yaml("Q", 4, 4, std::vector<double>(16, 2.0));
    text += "rms: 0.25\ncomment: \"from the lab\"\nnested:\n   a: 1\n   b: [1, 2]\n";
    write_text(file, text);
    Result<StereoCalibration> back = read_calibration(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    expect_same(*back, sample_calibration());
}

// The form of OpenCV's stereo_calib sample (cv::FileStorage << Mat), with the image size added.
TEST(Calibration, ReadsWhatCvFileStorageWritesDirectly) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    const StereoCalibration c = sample_calibration();
    {
        cv::FileStorage fs(file.string(), cv::FileStorage::WRITE);
        ASSERT_TRUE(fs.isOpened());
        fs << "image_width" << 64 << "image_height" << 48;
        fs << "M1" << cv::Mat(c.M1) << "D1" << c.D1 << "M2" << cv::Mat(c.M2) << "D2" << c.D2;
        fs << "R" << cv::Mat(c.R) << "T" << cv::Mat(c.T_mm);
        fs << "R1" << cv::Mat::eye(3, 3, CV_64F) << "P1" << cv::Mat::zeros(3, 4, CV_64F);
        fs << "Q" << cv::Mat::eye(4, 4, CV_64F);
    }
    Result<StereoCalibration> back = read_calibration(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    expect_same(*back, c);
}

TEST(Calibration, AcceptsColumnVectorsAndFloatMatrices) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    const StereoCalibration c = sample_calibration();
    {
        cv::FileStorage fs(file.string(), cv::FileStorage::WRITE);
        fs << "image_width" << 64 << "image_height" << 48;
        cv::Mat m1f;
        cv::Mat(c.M1).convertTo(m1f, CV_32F);
        fs << "M1" << m1f << "D1" << c.D1.t() << "M2" << cv::Mat(c.M2) << "D2" << c.D2;
        fs << "R" << cv::Mat(c.R) << "T" << cv::Mat(c.T_mm).t();
    }
    Result<StereoCalibration> back = read_calibration(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_EQ(back->D1.rows, 1);
    EXPECT_EQ(back->D1.cols, 5);
    EXPECT_EQ(back->T_mm, c.T_mm);
    EXPECT_NEAR(back->M1(0, 2), c.M1(0, 2), 1e-5);
}

TEST(Calibration, HandWrittenYamlWithoutHeaderIsRead) {
    TempDir tmp;
    std::string text = calib_text(valid_entries());
    text = text.substr(text.find("---\n") + 4);
    const fs::path file = tmp.path() / "calib.yml";
    write_text(file, text);
    Result<StereoCalibration> c = read_calibration(file);
    ASSERT_TRUE(c.ok()) << c.error().message;
    EXPECT_EQ(c->T_mm, cv::Vec3d(-100, 0, 0));
}

TEST(Calibration, MissingFile) {
    TempDir tmp;
    Result<StereoCalibration> c = read_calibration(tmp.path() / "calib.yml");
    ASSERT_FALSE(c.ok());
    EXPECT_EQ(c.error().code, Errc::not_found);
    EXPECT_THAT(c.error().message, HasSubstr("calib.yml"));
}

TEST(Calibration, EachMissingKeyIsNamed) {
    TempDir tmp;
    for (const std::string& key : kKeys) {
        auto entries = valid_entries();
        entries.erase(key);
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_FALSE(c.ok()) << key;
        EXPECT_EQ(c.error().code, Errc::not_found) << key;
        EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key '" + key + "' is missing"));
    }
}

TEST(Calibration, WrongMatrixSize) {
    TempDir tmp;
    auto entries = valid_entries();
    entries["M2"] = matrix_yaml("M2", 3, 4, std::vector<double>(12, 1.0));
    Result<StereoCalibration> c = read_entries(tmp, entries);
    ASSERT_FALSE(c.ok());
    EXPECT_EQ(c.error().code, Errc::parse_error);
    EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'M2' must be a 3x3 matrix, got 3x4"));

    entries = valid_entries();
    entries["T"] = matrix_yaml("T", 2, 1, {1, 2});
    c = read_entries(tmp, entries);
    ASSERT_FALSE(c.ok());
    EXPECT_THAT(c.error().message,
                HasSubstr("calib.yml: key 'T' must be a 3x1 or 1x3 matrix, got 2x1"));

    entries = valid_entries();
    entries["R"] = matrix_yaml("R", 1, 9, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    c = read_entries(tmp, entries);
    ASSERT_FALSE(c.ok());
    EXPECT_THAT(c.error().message, HasSubstr("key 'R' must be a 3x3 matrix, got 1x9"));
}

TEST(Calibration, DistortionLengths) {
    TempDir tmp;
    for (int n : {4, 5, 8, 12, 14}) {
        auto entries = valid_entries();
        entries["D2"] = matrix_yaml("D2", n, 1, std::vector<double>(n, 0.0));
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_TRUE(c.ok()) << n << ": " << c.error().message;
        EXPECT_EQ(c->D2.size(), cv::Size(n, 1));
    }
    for (auto [rows, cols] : {std::pair{1, 3}, std::pair{1, 6}, std::pair{2, 5}}) {
        auto entries = valid_entries();
        entries["D2"] = matrix_yaml("D2", rows, cols, std::vector<double>(rows * cols, 0.0));
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_FALSE(c.ok());
        EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'D2' must be a 1xN or Nx1"));
    }
}

TEST(Calibration, RMustBeAProperRotation) {
    TempDir tmp;
    const std::vector<std::vector<double>> bad = {
        {1.01, 0, 0, 0, 1, 0, 0, 0, 1},  // not orthonormal
        {1, 0, 0, 0, 1, 0, 0, 0, -1},    // orthonormal, det -1 (a reflection)
        {0, 0, 0, 0, 0, 0, 0, 0, 0},
    };
    for (const auto& r : bad) {
        auto entries = valid_entries();
        entries["R"] = matrix_yaml("R", 3, 3, r);
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_FALSE(c.ok());
        EXPECT_EQ(c.error().code, Errc::parse_error);
        EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'R' must be a rotation"));
    }
    // Within 1e-6 is accepted (rotations written with 6 decimals).
    auto entries = valid_entries();
    entries["R"] = matrix_yaml("R", 3, 3, {1, 0, 0, 0, 0.9999998, 0, 0, 0, 1.0000002});
    EXPECT_TRUE(read_entries(tmp, entries).ok());
}

TEST(Calibration, ImageSizeMustBeAPositiveInteger) {
    TempDir tmp;
    for (const std::string v : {"0", "-64", "64.5", "abc", "[64]", "70000"}) {
        auto entries = valid_entries();
        entries["image_height"] = "image_height: " + v + "\n";
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_FALSE(c.ok()) << v;
        EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'image_height'")) << v;
    }
}

TEST(Calibration, ValuesMustBeFiniteNumbers) {
    TempDir tmp;
    auto entries = valid_entries();
    entries["M1"] = matrix_yaml("M1", 3, 3, {80, 0, 32, 0, 80, 24, 0, 0, 1});
    entries["M1"].replace(entries["M1"].find("[ 80"), 4, "[ .nan");
    Result<StereoCalibration> c = read_entries(tmp, entries);
    ASSERT_FALSE(c.ok());
    EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'M1' must have finite values"));

    entries = valid_entries();
    entries["T"] = "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ 1, x, 3 ]\n";
    c = read_entries(tmp, entries);
    ASSERT_FALSE(c.ok());
    EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'T'"));
}

TEST(Calibration, MalformedMatrixNodes) {
    TempDir tmp;
    const std::vector<std::string> bad = {
        "M1: 5\n",
        "M1: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n",
        "M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1, 2 ]\n",
        "M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: x\n   data: [ 1, 2, 3 ]\n",
        "M1: !!opencv-matrix\n   rows: 100000\n   cols: 100000\n   dt: d\n   data: [ 1 ]\n",
        "M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: 7\n",
    };
    for (const std::string& m1 : bad) {
        auto entries = valid_entries();
        entries["M1"] = m1;
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_FALSE(c.ok()) << m1;
        EXPECT_EQ(c.error().code, Errc::parse_error) << m1;
        EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'M1'")) << m1;
    }
}

TEST(Calibration, YamlParseErrorsGiveTheLine) {
    TempDir tmp;
    auto entries = valid_entries();
    // OpenCV's parser itself rejects "3d" (it reads the dt as a number): line 8 of the file.
    entries["M1"] = "M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: 3d\n   data: [ 1 ]\n";
    Result<StereoCalibration> c = read_entries(tmp, entries);
    ASSERT_FALSE(c.ok());
    EXPECT_EQ(c.error().code, Errc::parse_error);
    EXPECT_THAT(c.error().message, HasSubstr("calib.yml: malformed YAML: line 8: "));
    // Without the %YAML line (which the reader then supplies) lines still count from the file.
    const fs::path file = tmp.path() / "calib.yml";
    write_text(file, "image_width: 64\nimage_height: 48\nM1: [1, 2\n");
    c = read_calibration(file);
    ASSERT_FALSE(c.ok());
    EXPECT_THAT(c.error().message, HasSubstr("calib.yml: malformed YAML: line 3: "));
}

// Inputs on which OpenCV 4.6's own YAML parser never returns (found by fuzz_take): the reader must
// refuse them before they reach cv::FileStorage. A hang here is the failure.
TEST(Calibration, YamlThatHangsOpenCvIsRefusedFirst) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    for (const std::string& text :
         {std::string("%YAML:1.0\n----A\n----:\n\n"),
          std::string("%YAM0\n----AM0\n----:\x96\n\n\xe2"),
          std::string("%YAML:1.0\n----A\n----\n\n"), std::string("%YAML:1.0\na: 1\n...\n-\n")}) {
        write_text(file, text);
        Result<StereoCalibration> c = read_calibration(file);
        ASSERT_FALSE(c.ok());
        EXPECT_EQ(c.error().code, Errc::parse_error);
        EXPECT_THAT(c.error().message, HasSubstr(file.string() + ": line "));
    }
}

TEST(Calibration, YamlShapeRules) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    const struct {
        std::string text, want;
    } cases[] = {
        {"%YAML:1.0\n---\n---\nimage_width: 64\n", "line 3: only one YAML document"},
        {"%YAML:1.0\nimage_width: 64\n---\nimage_height: 48\n", "line 3: only one YAML document"},
        {"%YAML:1.0\n  image_width: 64\n", "line 2: the top level must be a mapping"},
        {"- 1\n- 2\n", "line 1: the top level must be a mapping"},
        {"# only a comment\n", "no top-level keys"},
        {std::string("image_width: 64\n\0", 17), "NUL byte"},
    };
    for (const auto& c : cases) {
        write_text(file, c.text);
        Result<StereoCalibration> r = read_calibration(file);
        ASSERT_FALSE(r.ok()) << c.text;
        EXPECT_THAT(r.error().message, HasSubstr(c.want)) << c.text;
    }
    // A byte-order mark, comments and blank lines before the first key are fine.
    std::string text = calib_text(valid_entries());
    text.insert(text.find("---\n") + 4, "\n# made by hand\n\n");
    write_text(file, "\xEF\xBB\xBF" + text);
    Result<StereoCalibration> r = read_calibration(file);
    EXPECT_TRUE(r.ok()) << r.error().message;
}

TEST(Calibration, CameraMatrixShape) {
    TempDir tmp;
    auto entries = valid_entries();
    for (const std::vector<double>& m : std::vector<std::vector<double>>{
             {-80, 0, 32, 0, 80, 24, 0, 0, 1},   // negative focal length
             {80, 0.5, 32, 0, 80, 24, 0, 0, 1},  // skew: OpenCV's model has none
             {80, 0, 32, 0, 80, 24, 0, 0, 2},    // not normalised
             {80, 0, 32, 0, 80, 24, 0.1, 0, 1}}) {
        entries["M2"] = matrix_yaml("M2", 3, 3, m);
        Result<StereoCalibration> c = read_entries(tmp, entries);
        ASSERT_FALSE(c.ok());
        EXPECT_THAT(c.error().message, HasSubstr("calib.yml: key 'M2' must be a camera matrix"));
    }
}

TEST(Calibration, MalformedYamlSyntaxNamesTheFile) {
    TempDir tmp;
    const fs::path file = tmp.path() / "calib.yml";
    for (const std::string& text :
         {std::string("%YAML:1.0\nM1: [1, 2\nD1: {\n"), std::string("%YAML:1.0\n\"unclosed: 1\n"),
          std::string("%YAML:9.0\nimage_width: 64\n"), std::string("   \n"), std::string()}) {
        write_text(file, text);
        Result<StereoCalibration> c = read_calibration(file);
        ASSERT_FALSE(c.ok()) << text;
        EXPECT_EQ(c.error().code, Errc::parse_error) << text;
        EXPECT_THAT(c.error().message, HasSubstr(file.string() + ": ")) << text;
    }
}

TEST(ProjectPoints, OpticalAxisProjectsToThePrincipalPoint) {
    const StereoCalibration c = sample_calibration();
    std::vector<cv::Point2d> px;
    project_points(c, 0, {cv::Point3d(0, 0, 1000)}, px);
    ASSERT_EQ(px.size(), 1u);
    EXPECT_NEAR(px[0].x, c.M1(0, 2), 1e-9);
    EXPECT_NEAR(px[0].y, c.M1(1, 2), 1e-9);

    // The right camera's optical axis, expressed in the left frame: X = R^T ((0,0,d) - T).
    const cv::Vec3d on_axis = c.R.t() * (cv::Vec3d(0, 0, 900) - c.T_mm);
    project_points(c, 1, {cv::Point3d(on_axis)}, px);
    ASSERT_EQ(px.size(), 1u);
    EXPECT_NEAR(px[0].x, c.M2(0, 2), 1e-9);
    EXPECT_NEAR(px[0].y, c.M2(1, 2), 1e-9);
}

TEST(ProjectPoints, View1UsesRAndT) {
    StereoCalibration c = sample_calibration();
    c.D1 = cv::Mat::zeros(1, 5, CV_64F);
    c.D2 = cv::Mat::zeros(1, 5, CV_64F);
    const std::vector<cv::Point3d> pts = {{10, -20, 800}, {-150, 40, 1200}};
    std::vector<cv::Point2d> px0, px1;
    project_points(c, 0, pts, px0);
    project_points(c, 1, pts, px1);
    ASSERT_EQ(px1.size(), pts.size());
    for (size_t i = 0; i < pts.size(); ++i) {
        const cv::Vec3d x0 = c.M1 * cv::Vec3d(pts[i]);
        EXPECT_NEAR(px0[i].x, x0[0] / x0[2], 1e-9);
        EXPECT_NEAR(px0[i].y, x0[1] / x0[2], 1e-9);
        const cv::Vec3d x1 = c.M2 * (c.R * cv::Vec3d(pts[i]) + c.T_mm);
        EXPECT_NEAR(px1[i].x, x1[0] / x1[2], 1e-9);
        EXPECT_NEAR(px1[i].y, x1[1] / x1[2], 1e-9);
    }
}

TEST(ProjectPoints, AppliesDistortion) {
    StereoCalibration c = sample_calibration();
    c.D1 = cv::Mat::zeros(1, 5, CV_64F);
    std::vector<cv::Point2d> undistorted, distorted;
    const std::vector<cv::Point3d> pts = {{200, 150, 1000}};
    project_points(c, 0, pts, undistorted);
    c.D1.at<double>(0) = -0.2;  // barrel: off-axis points move toward the centre
    project_points(c, 0, pts, distorted);
    EXPECT_LT(distorted[0].x, undistorted[0].x);
    EXPECT_LT(distorted[0].y, undistorted[0].y);
}

TEST(ProjectPoints, EmptyInputGivesEmptyOutput) {
    std::vector<cv::Point2d> px = {{1, 2}};
    project_points(sample_calibration(), 1, {}, px);
    EXPECT_TRUE(px.empty());
}

}  // namespace
}  // namespace skincap::core
