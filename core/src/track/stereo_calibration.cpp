// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/stereo_calibration.hpp"

#include <cmath>
#include <string>
#include <utility>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace skincap::core {
namespace {

std::string size_text(cv::Size s) {
    return std::to_string(s.width) + "x" + std::to_string(s.height);
}

// OpenCV reports failures by exception; core reports them as values.
Error opencv_error(const std::string& what, const cv::Exception& e) {
    return make_error(Errc::internal, what + ": OpenCV error in " + e.func + ": " + e.err);
}

Status check_board(cv::Size board) {
    // A board needs at least 2x2 inner corners to define a plane pose.
    if (board.width < 2 || board.height < 2)
        return make_error(Errc::invalid_argument,
                          "board must have at least 2x2 inner corners, got " + size_text(board));
    return {};
}

Result<cv::Mat> to_gray(const cv::Mat& image, const std::string& name) {
    if (image.empty())
        return make_error(Errc::invalid_argument, "image " + name + " is empty");
    if (image.depth() != CV_8U)
        return make_error(Errc::invalid_argument, "image " + name + " is not 8-bit");
    if (image.channels() == 1)
        return image;
    cv::Mat gray;
    if (image.channels() == 3)
        cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    else if (image.channels() == 4)
        cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
    else
        return make_error(Errc::invalid_argument, "image " + name + " has " +
                                                      std::to_string(image.channels()) +
                                                      " channels (1, 3 or 4 expected)");
    return gray;
}

// Returns whether the whole board was found; corners row by row.
bool find_board(const cv::Mat& gray, cv::Size board, CornerDetector detector,
                std::vector<cv::Point2f>& corners_px) {
    corners_px.clear();
    bool found = false;
    if (detector == CornerDetector::sector_based) {
        found = cv::findChessboardCornersSB(
            gray, board, corners_px,
            cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
    } else {
        found = cv::findChessboardCorners(
            gray, board, corners_px, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
        if (found) {
            // Half-size 5 = an 11x11 search window: smaller than a square on the boards we shoot,
            // so the window never reaches a neighbouring corner.
            cv::cornerSubPix(
                gray, corners_px, cv::Size(5, 5), cv::Size(-1, -1),
                cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.001));
        }
    }
    if (!found || corners_px.size() != static_cast<std::size_t>(board.area())) {
        corners_px.clear();
        return false;
    }
    return true;
}

std::vector<cv::Point3f> board_points_mm(cv::Size board, double square_mm) {
    std::vector<cv::Point3f> pts;
    pts.reserve(static_cast<std::size_t>(board.area()));
    for (int row = 0; row < board.height; ++row)
        for (int col = 0; col < board.width; ++col)
            pts.emplace_back(static_cast<float>(col * square_mm),
                             static_cast<float>(row * square_mm), 0.0f);
    return pts;
}

// Residuals of both views of one pair as a function of the board pose in the left camera
// (rvec, tvec), the rig fixed: the quantity cv::stereoCalibrate minimises, restricted to one pair.
class PairPoseResidual : public cv::LMSolver::Callback {
  public:
    PairPoseResidual(const std::vector<cv::Point3f>& board_mm, const std::vector<cv::Point2f>& l_px,
                     const std::vector<cv::Point2f>& r_px, const StereoCalibration& calib)
        : board_mm_(board_mm), l_px_(l_px), r_px_(r_px), calib_(calib) {
        cv::Rodrigues(cv::Mat(calib.R), rig_rvec_);
        rig_tvec_ = cv::Mat(calib.T_mm).clone();
    }

    bool compute(cv::InputArray param, cv::OutputArray err, cv::OutputArray jac) const override {
        const cv::Mat p = param.getMat();
        const cv::Mat rvec_l = p.rowRange(0, 3).clone();
        const cv::Mat tvec_l = p.rowRange(3, 6).clone();
        cv::Mat rvec_r, tvec_r, dr3dr1, dr3dt1, dr3dr2, dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2;
        // Right-view pose: x_r = R (R_l X + t_l) + T.
        cv::composeRT(rvec_l, tvec_l, rig_rvec_, rig_tvec_, rvec_r, tvec_r, dr3dr1, dr3dt1, dr3dr2,
                      dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2);

        const bool want_jac = jac.needed();
        std::vector<cv::Point2f> proj_l, proj_r;
        cv::Mat j_l, j_r;
        if (want_jac) {
            cv::projectPoints(board_mm_, rvec_l, tvec_l, cv::Mat(calib_.M1), calib_.D1, proj_l,
                              j_l);
            cv::projectPoints(board_mm_, rvec_r, tvec_r, cv::Mat(calib_.M2), calib_.D2, proj_r,
                              j_r);
        } else {
            cv::projectPoints(board_mm_, rvec_l, tvec_l, cv::Mat(calib_.M1), calib_.D1, proj_l);
            cv::projectPoints(board_mm_, rvec_r, tvec_r, cv::Mat(calib_.M2), calib_.D2, proj_r);
        }

        const int n = static_cast<int>(board_mm_.size());
        err.create(4 * n, 1, CV_64F);
        cv::Mat e = err.getMat();
        for (int i = 0; i < n; ++i) {
            e.at<double>(2 * i) = proj_l[i].x - l_px_[i].x;
            e.at<double>(2 * i + 1) = proj_l[i].y - l_px_[i].y;
            e.at<double>(2 * n + 2 * i) = proj_r[i].x - r_px_[i].x;
            e.at<double>(2 * n + 2 * i + 1) = proj_r[i].y - r_px_[i].y;
        }
        if (want_jac) {
            jac.create(4 * n, 6, CV_64F);
            cv::Mat J = jac.getMat();
            // projectPoints' Jacobian columns: rvec (0..2), tvec (3..5), then intrinsics.
            j_l.colRange(0, 6).copyTo(J.rowRange(0, 2 * n));
            cv::Mat d_rvec_r, d_tvec_r;  // 3x6: d(rvec_r) / d(rvec_l, tvec_l), same for tvec_r
            cv::hconcat(dr3dr1, dr3dt1, d_rvec_r);
            cv::hconcat(dt3dr1, dt3dt1, d_tvec_r);
            cv::Mat j_right = j_r.colRange(0, 3) * d_rvec_r + j_r.colRange(3, 6) * d_tvec_r;
            j_right.copyTo(J.rowRange(2 * n, 4 * n));
        }
        return true;
    }

  private:
    const std::vector<cv::Point3f>& board_mm_;
    const std::vector<cv::Point2f>& l_px_;
    const std::vector<cv::Point2f>& r_px_;
    const StereoCalibration& calib_;
    cv::Mat rig_rvec_, rig_tvec_;
};

cv::Mat as_row_f64(const cv::Mat& m) {
    cv::Mat out;
    m.reshape(1, 1).convertTo(out, CV_64F);
    return out;
}

bool all_finite(const cv::Mat& m) {
    return cv::checkRange(m);
}

// RMS over both views' points of one pair, with the board pose re-estimated for the pair.
double pair_rms_px(const std::vector<cv::Point3f>& board_mm, const PairCorners& pc,
                   const StereoCalibration& calib) {
    cv::Mat rvec, tvec;
    cv::solvePnP(board_mm, pc.left_px, cv::Mat(calib.M1), calib.D1, rvec, tvec);
    cv::Mat param;
    cv::vconcat(rvec, tvec, param);
    param.convertTo(param, CV_64F);
    auto residual = cv::makePtr<PairPoseResidual>(board_mm, pc.left_px, pc.right_px, calib);
    cv::LMSolver::create(residual, 100)->run(param);
    cv::Mat err;
    residual->compute(param, err, cv::noArray());
    // err holds x and y per point: mean of squared point distances = 2 * mean(err^2).
    const double sum_sq = err.dot(err);
    return std::sqrt(sum_sq / (static_cast<double>(err.rows) / 2.0));
}

}  // namespace

Result<StereoImagePair> load_image_pair(const std::filesystem::path& left,
                                        const std::filesystem::path& right) {
    StereoImagePair pair;
    pair.left_name = left.filename().string();
    pair.right_name = right.filename().string();
    for (int view = 0; view < 2; ++view) {
        const std::filesystem::path& file = view == 0 ? left : right;
        std::error_code ec;
        if (!std::filesystem::is_regular_file(file, ec))
            return make_error(Errc::not_found, "image " + file.string() + " not found");
        cv::Mat image;
        try {
            image = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
        } catch (const cv::Exception& e) {
            return opencv_error("reading image " + file.string(), e);
        }
        if (image.empty())
            return make_error(Errc::io_error, "cannot read image " + file.string() +
                                                  " (unreadable or not an image)");
        (view == 0 ? pair.left : pair.right) = std::move(image);
    }
    return pair;
}

Result<PairCorners> find_pair_corners(const StereoImagePair& pair, cv::Size board,
                                      const StereoCalibrationOptions& options) {
    if (auto s = check_board(board); !s)
        return s.error();
    PairCorners pc;
    pc.left_name = pair.left_name;
    pc.right_name = pair.right_name;
    auto left = to_gray(pair.left, pair.left_name);
    if (!left)
        return left.error();
    auto right = to_gray(pair.right, pair.right_name);
    if (!right)
        return right.error();
    pc.left_size_px = left->size();
    pc.right_size_px = right->size();
    try {
        pc.found_left = find_board(*left, board, options.detector, pc.left_px);
        pc.found_right = find_board(*right, board, options.detector, pc.right_px);
    } catch (const cv::Exception& e) {
        return opencv_error("finding the board in " + pair.left_name + " / " + pair.right_name, e);
    }
    return pc;
}

Result<StereoCalibrationResult> calibrate_stereo_from_corners(
    const std::vector<PairCorners>& pairs, cv::Size board, double square_mm,
    const StereoCalibrationOptions& options) {
    if (auto s = check_board(board); !s)
        return s.error();
    if (!(square_mm > 0.0) || !std::isfinite(square_mm))
        return make_error(Errc::invalid_argument,
                          "square size must be > 0 mm, got " + std::to_string(square_mm));
    if (pairs.empty())
        return make_error(Errc::invalid_argument, "no image pairs given");

    // One image size for both cameras and all pairs, rejected pairs included: a stray image of
    // another size means the wrong files were given.
    const cv::Size size_px = pairs.front().left_size_px;
    const std::string& size_ref = pairs.front().left_name;
    if (size_px.empty())
        return make_error(Errc::invalid_argument, "image " + size_ref + " has no size");
    for (const PairCorners& pc : pairs) {
        for (int view = 0; view < 2; ++view) {
            const cv::Size s = view == 0 ? pc.left_size_px : pc.right_size_px;
            const std::string& name = view == 0 ? pc.left_name : pc.right_name;
            if (s != size_px)
                return make_error(Errc::invalid_argument, "image size mismatch: " + name + " is " +
                                                              size_text(s) + ", " + size_ref +
                                                              " is " + size_text(size_px));
        }
    }

    StereoCalibrationResult out;
    std::vector<const PairCorners*> used;
    const auto n_corners = static_cast<std::size_t>(board.area());
    for (std::size_t i = 0; i < pairs.size(); ++i) {
        const PairCorners& pc = pairs[i];
        if (pc.found() && pc.left_px.size() == n_corners && pc.right_px.size() == n_corners) {
            used.push_back(&pc);
            out.report.pairs.push_back(PairReport{i, pc.left_name, pc.right_name, 0.0});
            continue;
        }
        std::string reason = "board not found in ";
        if (!pc.found_left && !pc.found_right)
            reason += pc.left_name + " and " + pc.right_name;
        else if (!pc.found_left)
            reason += pc.left_name;
        else if (!pc.found_right)
            reason += pc.right_name;
        else
            reason = "wrong number of corners";
        out.report.rejected.push_back(RejectedPair{i, pc.left_name, pc.right_name, reason});
    }
    const std::size_t min_pairs = options.min_pairs < 1 ? 1 : options.min_pairs;
    if (used.size() < min_pairs)
        return make_error(Errc::invalid_argument, "only " + std::to_string(used.size()) + " of " +
                                                      std::to_string(pairs.size()) +
                                                      " pairs show the board in both views (" +
                                                      std::to_string(min_pairs) + " needed)");

    const std::vector<cv::Point3f> board_mm = board_points_mm(board, square_mm);
    std::vector<std::vector<cv::Point3f>> object_mm(used.size(), board_mm);
    std::vector<std::vector<cv::Point2f>> left_px, right_px;
    for (const PairCorners* pc : used) {
        left_px.push_back(pc->left_px);
        right_px.push_back(pc->right_px);
    }

    StereoCalibration& calib = out.calib;
    calib.image_size = size_px;
    try {
        // Each camera alone first: the stereo step then starts from good intrinsics and only has
        // to add R, T, instead of finding everything at once from a rough guess.
        cv::Mat m1, d1, m2, d2;
        std::vector<cv::Mat> rvecs, tvecs;
        out.report.left_rms_px =
            cv::calibrateCamera(object_mm, left_px, size_px, m1, d1, rvecs, tvecs);
        out.report.right_rms_px =
            cv::calibrateCamera(object_mm, right_px, size_px, m2, d2, rvecs, tvecs);

        cv::Mat r, t, e, f, per_view_px;
        const int flags =
            options.refine_intrinsics ? cv::CALIB_USE_INTRINSIC_GUESS : cv::CALIB_FIX_INTRINSIC;
        out.report.stereo_rms_px = cv::stereoCalibrate(
            object_mm, left_px, right_px, m1, d1, m2, d2, size_px, r, t, e, f, per_view_px, flags,
            cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-6));

        if (!all_finite(m1) || !all_finite(d1) || !all_finite(m2) || !all_finite(d2) ||
            !all_finite(r) || !all_finite(t) || !std::isfinite(out.report.stereo_rms_px))
            return make_error(Errc::internal, "calibration did not converge (non-finite result)");
        m1.convertTo(m1, CV_64F);
        m2.convertTo(m2, CV_64F);
        r.convertTo(r, CV_64F);
        t.convertTo(t, CV_64F);
        calib.M1 = cv::Matx33d(m1);
        calib.M2 = cv::Matx33d(m2);
        calib.D1 = as_row_f64(d1);
        calib.D2 = as_row_f64(d2);
        calib.R = cv::Matx33d(r);
        calib.T_mm = cv::Vec3d(t.reshape(1, 3));

        for (std::size_t k = 0; k < used.size(); ++k)
            out.report.pairs[k].rms_px = pair_rms_px(board_mm, *used[k], calib);
    } catch (const cv::Exception& e) {
        return opencv_error("stereo calibration", e);
    }
    return out;
}

Result<StereoCalibrationResult> calibrate_stereo(
    const std::vector<StereoImagePair>& pairs, cv::Size board, double square_mm,
    const StereoCalibrationOptions& options,
    const std::function<void(std::size_t index, const PairCorners&)>& on_pair) {
    std::vector<PairCorners> corners;
    corners.reserve(pairs.size());
    for (std::size_t i = 0; i < pairs.size(); ++i) {
        auto pc = find_pair_corners(pairs[i], board, options);
        if (!pc)
            return pc.error();
        if (on_pair)
            on_pair(i, *pc);
        corners.push_back(std::move(*pc));
    }
    return calibrate_stereo_from_corners(corners, board, square_mm, options);
}

Result<double> stereo_pair_rms_px(const StereoCalibration& calib, const PairCorners& pair,
                                  cv::Size board, double square_mm) {
    if (auto s = check_board(board); !s)
        return s.error();
    if (!(square_mm > 0.0) || !std::isfinite(square_mm))
        return make_error(Errc::invalid_argument,
                          "square size must be > 0 mm, got " + std::to_string(square_mm));
    const auto n_corners = static_cast<std::size_t>(board.area());
    if (!pair.found() || pair.left_px.size() != n_corners || pair.right_px.size() != n_corners)
        return make_error(
            Errc::invalid_argument,
            "pair " + pair.left_name + " / " + pair.right_name + " lacks the board in a view");
    try {
        return pair_rms_px(board_points_mm(board, square_mm), pair, calib);
    } catch (const cv::Exception& e) {
        return opencv_error("reprojecting " + pair.left_name + " / " + pair.right_name, e);
    }
}

}  // namespace skincap::core
