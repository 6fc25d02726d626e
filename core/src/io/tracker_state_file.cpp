// SPDX-License-Identifier: Apache-2.0
// The tracker snapshot file (TrackerSnapshot): OpenCV FileStorage YAML, one matrix per field.
#include "skincap/core/io/tracker_state_file.hpp"

#include <string>

#include <opencv2/core.hpp>

#include "vertex_storage.hpp"

namespace skincap::core {

namespace {

constexpr int kVersion = 1;

template <typename T>
cv::Mat column(const std::vector<T>& v, int type) {
    cv::Mat m(int(v.size()), 1, type);
    for (size_t i = 0; i < v.size(); ++i)
        m.at<T>(int(i), 0) = v[i];
    return m;
}

}  // namespace

Status save_tracker_snapshot(const std::filesystem::path& file, const TrackerSnapshot& s) {
    const int n = int(s.vertex_count());
    return detail::save_storage(file, [&](cv::FileStorage& fs) {
        cv::Mat uv(n, 2, CV_32S), pos(n, 3, CV_32F), px(n, 4, CV_32F), kind(n, 6, CV_32S);
        for (int i = 0; i < n; ++i) {
            const size_t k = size_t(i);
            uv.at<int>(i, 0) = s.grid_uv[k].x;
            uv.at<int>(i, 1) = s.grid_uv[k].y;
            pos.at<float>(i, 0) = s.pos_mm[k].x;
            pos.at<float>(i, 1) = s.pos_mm[k].y;
            pos.at<float>(i, 2) = s.pos_mm[k].z;
            for (size_t v = 0; v < 2; ++v) {
                px.at<float>(i, int(2 * v)) = s.px[v][k].x;
                px.at<float>(i, int(2 * v + 1)) = s.px[v][k].y;
                kind.at<int>(i, int(3 * v)) = s.found[v][k];
                kind.at<int>(i, int(3 * v + 1)) = s.polarity[v][k];
                kind.at<int>(i, int(3 * v + 2)) = s.bright[v][k];
            }
        }
        fs << "skincap_tracker_state_version" << kVersion << "frames" << double(s.frames)
           << "grid_uv" << uv << "pos_mm" << pos << "state" << column(s.state, CV_8U) << "image_px"
           << px << "corner_kind" << kind;
    });
}

Result<TrackerSnapshot> load_tracker_snapshot(const std::filesystem::path& file) {
    const std::string name = file.string();
    try {
        cv::FileStorage fs;
        if (auto st = detail::open_storage(file,
                                           {"skincap_tracker_state_version", "frames", "grid_uv",
                                            "pos_mm", "state", "image_px", "corner_kind"},
                                           fs);
            !st)
            return st.error();
        if (!fs["skincap_tracker_state_version"].isInt() ||
            int(fs["skincap_tracker_state_version"]) != kVersion)
            return make_error(Errc::parse_error,
                              name + ": unsupported skincap_tracker_state_version");
        const double frames = double(fs["frames"]);
        if (!(frames >= 0 && frames < 1e15))
            return make_error(Errc::parse_error, name + ": key 'frames' out of range");
        cv::Mat uv, pos, state, px, kind;
        if (auto st = detail::read_vertex_arrays(fs, name, "grid_uv", uv,
                                                 {{"pos_mm", &pos, 3, CV_32F},
                                                  {"state", &state, 1, CV_8U},
                                                  {"image_px", &px, 4, CV_32F},
                                                  {"corner_kind", &kind, 6, CV_32S}});
            !st)
            return st.error();
        const int n = uv.rows;
        TrackerSnapshot s;
        s.frames = uint64_t(frames);
        const size_t N = size_t(n);
        s.grid_uv.resize(N);
        s.pos_mm.resize(N);
        s.state.resize(N);
        for (size_t v = 0; v < 2; ++v) {
            s.px[v].resize(N);
            s.found[v].resize(N);
            s.polarity[v].resize(N);
            s.bright[v].resize(N);
        }
        for (int i = 0; i < n; ++i) {
            const size_t k = size_t(i);
            s.grid_uv[k] = {uv.at<int>(i, 0), uv.at<int>(i, 1)};
            s.pos_mm[k] = {pos.at<float>(i, 0), pos.at<float>(i, 1), pos.at<float>(i, 2)};
            s.state[k] = state.at<uint8_t>(i, 0);
            for (size_t v = 0; v < 2; ++v) {
                s.px[v][k] = {px.at<float>(i, int(2 * v)), px.at<float>(i, int(2 * v + 1))};
                const int found = kind.at<int>(i, int(3 * v));
                const int pol = kind.at<int>(i, int(3 * v + 1));
                const int bright = kind.at<int>(i, int(3 * v + 2));
                if (found < 0 || found > 1 || pol < -1 || pol > 1 || bright < 0 || bright > 0xFFFF)
                    return make_error(Errc::parse_error, name + ": key 'corner_kind' row " +
                                                             std::to_string(i) + " out of range");
                s.found[v][k] = uint8_t(found);
                s.polarity[v][k] = int8_t(pol);
                s.bright[v][k] = uint16_t(bright);
            }
        }
        return s;
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, name + ": " + e.what());
    }
}

}  // namespace skincap::core
