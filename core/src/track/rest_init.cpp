// SPDX-License-Identifier: Apache-2.0
#include <string>

#include "skincap/core/track/rest_model.hpp"

namespace skincap::core {

Result<RestModel> rest_model_from_images(const cv::Mat& left, const cv::Mat& right,
                                         const StereoCalibration& calib, double square_mm,
                                         const XCornerParams& xcorner, const RestParams& params,
                                         RestDiagnostics* diag) {
    std::array<std::vector<LatticePoint>, 2> pts;
    const cv::Mat* img[2] = {&left, &right};
    std::vector<XCorner> found;
    for (int v = 0; v < 2; ++v) {
        if (img[v]->type() != CV_8UC1 || img[v]->size() != calib.image_size) {
            return make_error(Errc::invalid_argument,
                              std::string(v == 0 ? "left" : "right") +
                                  " rest image is not 8-bit grey of the calibration's size");
        }
        if (auto s = detect_xcorners(*img[v], xcorner, found); !s)
            return s.error();
        for (const XCorner& c : found)
            pts[size_t(v)].push_back({c.position_px, c.polarity});
    }
    return build_rest_model(pts, calib, square_mm, params, diag);
}

}  // namespace skincap::core
