// SPDX-License-Identifier: Apache-2.0
// calib.yml: OpenCV FileStorage YAML in the names of OpenCV's stereo_calib sample (M1 D1 M2 D2 R
// T), plus image_width and image_height; T in millimetres. Spec: docs/take-format.md.
#include "skincap/core/io/calibration_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <opencv2/calib3d.hpp>

#include "take_internal.hpp"

namespace skincap::core {

namespace fs = std::filesystem;

namespace detail {

namespace {

std::string shape(int rows, int cols) {
    return std::to_string(rows) + "x" + std::to_string(cols);
}

std::string number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

// Reads an !!opencv-matrix node (rows, cols, dt, data) into a CV_64F matrix. By hand rather than
// with `node >> mat`: OpenCV's reader allocates rows x cols before looking at the data and throws
// on a mismatch; this checks the node against the text first and names the key in every error.
Result<cv::Mat> read_matrix(const cv::FileNode& node, const std::string& file,
                            const std::string& key) {
    if (!node.isMap()) {
        return key_error(file, key,
                         "must be an OpenCV matrix (!!opencv-matrix with rows, cols, dt, data)");
    }
    constexpr int kMaxSide = 1024;  // far above any matrix of calib.yml; keeps rows*cols small
    const cv::FileNode rows_node = node["rows"], cols_node = node["cols"];
    if (!rows_node.isInt() || !cols_node.isInt())
        return key_error(file, key, "must have integer 'rows' and 'cols'");
    const int rows = static_cast<int>(rows_node), cols = static_cast<int>(cols_node);
    if (rows < 1 || rows > kMaxSide || cols < 1 || cols > kMaxSide) {
        return key_error(file, key,
                         "must have 'rows' and 'cols' in 1.." + std::to_string(kMaxSide) +
                             ", got " + shape(rows, cols));
    }
    const cv::FileNode dt_node = node["dt"];
    const std::string dt = dt_node.isString() ? static_cast<std::string>(dt_node) : std::string();
    // One-channel element types of OpenCV's dt codes; the values are read as decimals anyway.
    if (dt.size() != 1 || std::string_view("ucwsifd").find(dt[0]) == std::string_view::npos)
        return key_error(file, key, "must have 'dt' one of u, c, w, s, i, f, d (one channel)");
    const cv::FileNode data = node["data"];
    if (!data.isSeq())
        return key_error(file, key, "must have a sequence 'data'");
    const size_t expected = static_cast<size_t>(rows) * static_cast<size_t>(cols);
    if (data.size() != expected) {
        return key_error(file, key,
                         "has " + std::to_string(data.size()) + " values in 'data', but " +
                             shape(rows, cols) + " needs " + std::to_string(expected));
    }
    cv::Mat m(rows, cols, CV_64F);
    auto* out = m.ptr<double>();
    for (auto it = data.begin(); it != data.end(); ++it, ++out) {
        const cv::FileNode v = *it;
        if (v.isInt())
            *out = static_cast<int>(v);
        else if (v.isReal())
            *out = static_cast<double>(v);
        else
            return key_error(file, key, "has a 'data' value that is not a number");
    }
    return m;
}

template <int R, int C>
Result<cv::Matx<double, R, C>> read_fixed(const cv::FileStorage& storage, const std::string& file,
                                          const std::string& key, bool allow_transposed) {
    Result<cv::FileNode> node = yaml_key(storage, file, key);
    if (!node)
        return node.error();
    Result<cv::Mat> m = read_matrix(*node, file, key);
    if (!m)
        return m.error();
    const bool same = m->rows == R && m->cols == C;
    const bool transposed = allow_transposed && m->rows == C && m->cols == R;
    if (!same && !transposed) {
        std::string want = shape(R, C);
        if (allow_transposed)
            want += " or " + shape(C, R);
        return key_error(file, key,
                         "must be a " + want + " matrix, got " + shape(m->rows, m->cols));
    }
    cv::Matx<double, R, C> out;
    for (int i = 0; i < R * C; ++i)
        out.val[i] = m->ptr<double>()[i];  // row-major either way for a vector
    return out;
}

bool all_finite(const double* v, size_t n) {
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(v[i]))
            return false;
    }
    return true;
}

Status check_camera_matrix(const cv::Matx33d& m, const std::string& file, const std::string& key) {
    if (!all_finite(m.val, 9))
        return key_error(file, key, "must have finite values");
    // No skew: cv::projectPoints (OpenCV's camera model) would silently ignore it.
    if (m(0, 1) != 0 || m(1, 0) != 0 || m(2, 0) != 0 || m(2, 1) != 0 || m(2, 2) != 1 ||
        !(m(0, 0) > 0) || !(m(1, 1) > 0)) {
        return key_error(file, key,
                         "must be a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0");
    }
    return {};
}

Status check_distortion(const cv::Mat& d, const std::string& file, const std::string& key) {
    const int n = d.rows == 1 ? d.cols : d.cols == 1 ? d.rows : 0;
    if (d.empty() || d.channels() != 1 || (d.depth() != CV_64F && d.depth() != CV_32F) ||
        !(n == 4 || n == 5 || n == 8 || n == 12 || n == 14)) {
        return key_error(file, key,
                         "must be a 1xN or Nx1 matrix with N in {4, 5, 8, 12, 14}, got " +
                             shape(d.rows, d.cols));
    }
    cv::Mat d64;
    d.convertTo(d64, CV_64F);
    if (!all_finite(d64.ptr<double>(), d64.total()))
        return key_error(file, key, "must have finite values");
    return {};
}

Status check_rotation(const cv::Matx33d& r, const std::string& file, const std::string& key) {
    if (!all_finite(r.val, 9))
        return key_error(file, key, "must have finite values");
    constexpr double kTolerance = 1e-6;
    const cv::Matx33d e = r.t() * r - cv::Matx33d::eye();
    double max_dev = 0;
    for (double v : e.val)
        max_dev = std::max(max_dev, std::abs(v));
    const double det = cv::determinant(r);
    if (!(max_dev <= kTolerance) || !(std::abs(det - 1) <= kTolerance)) {
        return key_error(file, key,
                         "must be a rotation (R^T R = I and det R = +1 within 1e-6), got "
                         "max|R^T R - I| = " +
                             number(max_dev) + ", det R = " + number(det));
    }
    return {};
}

}  // namespace

Status validate_calibration(const StereoCalibration& calib, const std::string& file) {
    const auto side_ok = [](int v) { return v >= 1 && v <= kMaxImageSide; };
    const std::string range = "must be in 1.." + std::to_string(kMaxImageSide) + ", got ";
    if (!side_ok(calib.image_size.width))
        return key_error(file, "image_width", range + std::to_string(calib.image_size.width));
    if (!side_ok(calib.image_size.height))
        return key_error(file, "image_height", range + std::to_string(calib.image_size.height));
    if (Status s = check_camera_matrix(calib.M1, file, "M1"); !s)
        return s;
    if (Status s = check_distortion(calib.D1, file, "D1"); !s)
        return s;
    if (Status s = check_camera_matrix(calib.M2, file, "M2"); !s)
        return s;
    if (Status s = check_distortion(calib.D2, file, "D2"); !s)
        return s;
    if (Status s = check_rotation(calib.R, file, "R"); !s)
        return s;
    if (!all_finite(calib.T_mm.val, 3))
        return key_error(file, "T", "must have finite values");
    return {};
}

Result<StereoCalibration> parse_calibration_yaml(std::string_view text, const std::string& file) {
    return parse_yaml(text, file, [&](cv::FileStorage& storage) -> Result<StereoCalibration> {
        StereoCalibration c;
        int* sides[] = {&c.image_size.width, &c.image_size.height};
        const char* side_keys[] = {"image_width", "image_height"};
        for (int i = 0; i < 2; ++i) {
            Result<cv::FileNode> node = yaml_key(storage, file, side_keys[i]);
            if (!node)
                return node.error();
            Result<int64_t> v = yaml_int(*node, file, side_keys[i], 1, kMaxImageSide);
            if (!v)
                return v.error();
            *sides[i] = static_cast<int>(*v);
        }
        // In the order of the file, so the first problem is the one reported.
        for (int view = 0; view < 2; ++view) {
            const std::string n = std::to_string(view + 1);
            Result<cv::Matx33d> m = read_fixed<3, 3>(storage, file, "M" + n, false);
            if (!m)
                return m.error();
            (view == 0 ? c.M1 : c.M2) = *m;
            Result<cv::FileNode> d_node = yaml_key(storage, file, "D" + n);
            if (!d_node)
                return d_node.error();
            Result<cv::Mat> d = read_matrix(*d_node, file, "D" + n);
            if (!d)
                return d.error();
            if (Status s = check_distortion(*d, file, "D" + n); !s)
                return s.error();
            (view == 0 ? c.D1 : c.D2) = d->reshape(1, 1);  // 1xN, as the struct promises
        }
        Result<cv::Matx33d> r = read_fixed<3, 3>(storage, file, "R", false);
        if (!r)
            return r.error();
        c.R = *r;
        Result<cv::Matx31d> t = read_fixed<3, 1>(storage, file, "T", true);
        if (!t)
            return t.error();
        c.T_mm = cv::Vec3d((*t)(0), (*t)(1), (*t)(2));
        if (Status s = validate_calibration(c, file); !s)
            return s.error();
        return c;
    });
}

Result<std::string> format_calibration_yaml(const StereoCalibration& calib,
                                            const std::string& file) {
    if (Status s = validate_calibration(calib, file); !s)
        return make_error(Errc::invalid_argument, s.error().message);
    try {
        cv::FileStorage storage(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                            cv::FileStorage::FORMAT_YAML);
        storage.writeComment(
            "skincap stereo calibration (docs/take-format.md): left camera = world frame; "
            "x_right = R x_left + T; T in millimetres");
        storage << "image_width" << calib.image_size.width;
        storage << "image_height" << calib.image_size.height;
        for (int view = 0; view < 2; ++view) {
            const std::string n = std::to_string(view + 1);
            cv::Mat d;
            calib.distortion(view).convertTo(d, CV_64F);
            storage << "M" + n << cv::Mat(calib.intrinsics(view));
            storage << "D" + n << d.reshape(1, 1);
        }
        storage << "R" << cv::Mat(calib.R);
        storage << "T" << cv::Mat(calib.T_mm);
        return release_yaml(storage, file);
    } catch (const cv::Exception& e) {
        return make_error(Errc::internal, file + ": YAML writing failed: " + cv_error_text(e));
    }
}

}  // namespace detail

Result<StereoCalibration> read_calibration(const fs::path& file) {
    Result<std::string> text = read_file(file, kMaxYamlBytes);
    if (!text)
        return text.error();
    return detail::parse_calibration_yaml(*text, file.string());
}

Status write_calibration(const fs::path& file, const StereoCalibration& calib) {
    Result<std::string> text = detail::format_calibration_yaml(calib, file.string());
    if (!text)
        return text.error();
    return write_file_atomically(file, *text);
}

}  // namespace skincap::core
