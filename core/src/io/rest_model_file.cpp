// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/io/rest_model_file.hpp"

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <opencv2/core/persistence.hpp>

#include "vertex_storage.hpp"

namespace skincap::core {
namespace {

int64_t grid_key(cv::Point2i p) {
    return (int64_t(p.x) << 32) ^ int64_t(uint32_t(p.y));
}

constexpr int kMaxGridCoord = 1 << 20;  // |u|, |v| bound of grid_uv

}  // namespace

Status save_rest_model(const std::filesystem::path& file, const RestModel& m) {
    return detail::save_storage(file, [&](cv::FileStorage& fs) {
        const int n = int(m.topology->vertex_count());
        cv::Mat uv(n, 2, CV_32S), pos(n, 3, CV_32F), px0(n, 2, CV_32F), px1(n, 2, CV_32F),
            pol(n, 2, CV_8S);
        for (int i = 0; i < n; ++i) {
            uv.at<int>(i, 0) = m.topology->grid_uv[size_t(i)].x;
            uv.at<int>(i, 1) = m.topology->grid_uv[size_t(i)].y;
            pos.at<float>(i, 0) = m.rest_pos_mm[size_t(i)].x;
            pos.at<float>(i, 1) = m.rest_pos_mm[size_t(i)].y;
            pos.at<float>(i, 2) = m.rest_pos_mm[size_t(i)].z;
            px0.at<float>(i, 0) = m.rest_px[0][size_t(i)].x;
            px0.at<float>(i, 1) = m.rest_px[0][size_t(i)].y;
            px1.at<float>(i, 0) = m.rest_px[1][size_t(i)].x;
            px1.at<float>(i, 1) = m.rest_px[1][size_t(i)].y;
            pol.at<int8_t>(i, 0) = m.polarity[0][size_t(i)];
            pol.at<int8_t>(i, 1) = m.polarity[1][size_t(i)];
        }
        fs << "skincap_rest_model_version" << 1 << "square_mm" << m.square_mm << "mu_mm" << m.mu_mm
           << "sigma_mm" << m.sigma_mm << "right_rotation" << m.right_rotation << "right_offset"
           << m.right_offset << "grid_uv" << uv;
        // A fabric closed on itself (a sleeve's seam); absent for an open one, as before the
        // period existed.
        if (m.topology->period != cv::Point2i(0, 0))
            fs << "grid_period" << std::vector<int>{m.topology->period.x, m.topology->period.y};
        fs << "rest_pos_mm" << pos << "rest_px_left" << px0 << "rest_px_right" << px1 << "polarity"
           << pol;
    });
}

Result<RestModel> load_rest_model(const std::filesystem::path& file) {
    const std::string name = file.string();
    try {
        cv::FileStorage fs;
        if (auto st = detail::open_storage(
                file,
                {"skincap_rest_model_version", "square_mm", "mu_mm", "sigma_mm", "grid_uv",
                 "rest_pos_mm", "rest_px_left", "rest_px_right", "polarity"},
                fs);
            !st)
            return st.error();
        if (int(fs["skincap_rest_model_version"]) != 1)
            return make_error(Errc::parse_error, name + ": unsupported skincap_rest_model_version");
        RestModel m;
        fs["square_mm"] >> m.square_mm;
        fs["mu_mm"] >> m.mu_mm;
        fs["sigma_mm"] >> m.sigma_mm;
        fs["right_rotation"] >> m.right_rotation;
        if (!fs["right_offset"].empty())
            fs["right_offset"] >> m.right_offset;
        cv::Mat uv, pos, px0, px1, pol;
        if (auto st = detail::read_vertex_arrays(fs, name, "grid_uv", uv,
                                                 {{"rest_pos_mm", &pos, 3, CV_32F},
                                                  {"rest_px_left", &px0, 2, CV_32F},
                                                  {"rest_px_right", &px1, 2, CV_32F},
                                                  {"polarity", &pol, 2, CV_8S}});
            !st)
            return st.error();
        const int n = uv.rows;
        // Optional: absent in files of open fabrics (and in every file older than the key).
        cv::Point2i period{0, 0};
        if (const cv::FileNode gp = fs["grid_period"]; !gp.empty()) {
            // Twice the coordinate bound: a larger period could never wrap a vertex.
            auto valid = [](const cv::FileNode& x) {
                return x.isInt() && grid_period_ok(int(x), 2LL * kMaxGridCoord);
            };
            if (!gp.isSeq() || gp.size() != 2 || !valid(gp[0]) || !valid(gp[1]))
                return make_error(Errc::parse_error,
                                  name + ": key 'grid_period' must be [u, v], each 0 or " +
                                      std::to_string(kMinGridPeriod) + ".." +
                                      std::to_string(2 * kMaxGridCoord));
            period = {int(gp[0]), int(gp[1])};
        }
        if (!(m.square_mm > 0) || !(m.mu_mm > 0) || !(m.sigma_mm >= 0))
            return make_error(Errc::parse_error,
                              name + ": square_mm, mu_mm, sigma_mm out of range");
        std::vector<cv::Point2i> grid(static_cast<size_t>(n));
        std::unordered_map<int64_t, int> seen;
        for (int i = 0; i < n; ++i) {
            grid[size_t(i)] = {uv.at<int>(i, 0), uv.at<int>(i, 1)};
            if (std::abs(grid[size_t(i)].x) > kMaxGridCoord ||
                std::abs(grid[size_t(i)].y) > kMaxGridCoord ||
                !seen.emplace(grid_key(MeshTopology::wrapped(grid[size_t(i)], period)), i).second)
                return make_error(Errc::parse_error, name + ": grid_uv row " + std::to_string(i) +
                                                         " out of range or repeated");
            m.rest_pos_mm.push_back(
                {pos.at<float>(i, 0), pos.at<float>(i, 1), pos.at<float>(i, 2)});
            m.rest_px[0].push_back({px0.at<float>(i, 0), px0.at<float>(i, 1)});
            m.rest_px[1].push_back({px1.at<float>(i, 0), px1.at<float>(i, 1)});
            m.polarity[0].push_back(pol.at<int8_t>(i, 0));
            m.polarity[1].push_back(pol.at<int8_t>(i, 1));
        }
        m.topology =
            std::make_shared<MeshTopology>(MeshTopology::from_grid(std::move(grid), period));
        return m;
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, name + ": " + e.what());
    }
}

}  // namespace skincap::core
