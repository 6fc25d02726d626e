// SPDX-License-Identifier: Apache-2.0
// The rig's projection (the stereo calibration type itself is plain data).
#include "skincap/core/base/calibration.hpp"

#include <opencv2/calib3d.hpp>

namespace skincap::core {

void project_points(const StereoCalibration& calib, int view,
                    const std::vector<cv::Point3d>& pts_mm, std::vector<cv::Point2d>& out_px) {
    out_px.clear();
    if (pts_mm.empty())
        return;  // cv::projectPoints rejects an empty input
    try {
        cv::Vec3d rvec;
        cv::Rodrigues(calib.rotation(view), rvec);
        cv::projectPoints(pts_mm, rvec, calib.translation_mm(view), calib.intrinsics(view),
                          calib.distortion(view), out_px);
    } catch (const cv::Exception&) {
        // Only a calibration that validate_calibration would refuse gets here (e.g. a distortion
        // vector of the wrong length); the contract has no error channel, so say "no position".
        const double nan = std::numeric_limits<double>::quiet_NaN();
        out_px.assign(pts_mm.size(), cv::Point2d(nan, nan));
    }
}

}  // namespace skincap::core
