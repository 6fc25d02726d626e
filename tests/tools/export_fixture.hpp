// SPDX-License-Identifier: Apache-2.0
// Input for the `skincap export` tests: a small simulated take run through `skincap reconstruct`
// (as test_reconstruct.cpp does), and a rig of five joints along a line of its rest lattice, the
// middle one named by its pixel in frame 0's left image.
#pragma once

#include <stdlib.h>  // mkdtemp

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "run_skincap.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/core/io/rest_model_file.hpp"
#include "skincap/core/track/rest_model.hpp"

namespace skincap::test {

namespace fs = std::filesystem;

struct ExportInput {
    fs::path tmp, take, recon, rig;
    size_t frames = 0;
    std::vector<cv::Point2i> joint_uv;  // the five joints' corners, root first
    std::string error;                  // set if the input could not be made
};

inline ExportInput make_export_input(const std::string& prefix, size_t frames) {
    ExportInput in;
    std::string templ = (fs::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (::mkdtemp(templ.data()) == nullptr) {
        in.error = "mkdtemp failed";
        return in;
    }
    in.tmp = templ;
    in.take = in.tmp / "armtake";
    in.recon = in.tmp / "mesh";
    in.frames = frames;
    const ProgramRun sim =
        run_skincap("sim --scenario occlusion --frames " + std::to_string(frames) +
                    " --seed 3 --out " + quoted(in.take));
    if (sim.exit_code != 0) {
        in.error = sim.output;
        return in;
    }
    const ProgramRun rec =
        run_skincap("reconstruct --take " + quoted(in.take) + " --out " + quoted(in.recon));
    if (rec.exit_code != 0) {
        in.error = rec.output;
        return in;
    }
    auto f0 = core::read_ply(in.recon / "frame_000000.ply");
    if (!f0) {
        in.error = f0.error().message;
        return in;
    }
    // The line of constant u with the most corners that have all four neighbours (the simulated
    // suit is longest along v, like an arm); five of them, spread out.
    const core::MeshTopology& t = *f0->topology;
    std::map<int, std::vector<cv::Point2i>> rows;
    for (size_t i = 0; i < t.vertex_count(); ++i)
        if (std::all_of(t.neighbours[i].begin(), t.neighbours[i].end(),
                        [](int32_t n) { return n >= 0; }))
            rows[t.grid_uv[i].x].push_back(t.grid_uv[i]);
    std::vector<cv::Point2i> best;
    for (auto& [v, r] : rows)
        if (r.size() > best.size())
            best = r;
    if (best.size() < 5) {
        in.error = "no line of five interior corners";
        return in;
    }
    std::sort(best.begin(), best.end(), [](auto a, auto b) { return a.y < b.y; });
    for (size_t k = 0; k < 5; ++k)
        in.joint_uv.push_back(best[k * (best.size() - 1) / 4]);
    auto rest = core::load_rest_model(in.recon / "rest_model.yml");
    if (!rest) {
        in.error = rest.error().message;
        return in;
    }
    cv::Point2f px(-1, -1);
    for (size_t i = 0; i < rest->topology->vertex_count(); ++i)
        if (rest->topology->grid_uv[i] == in.joint_uv[2])
            px = rest->rest_px[0][i];
    const char* names[5] = {"shoulder", "upper_arm", "elbow", "forearm", "wrist"};
    in.rig = in.tmp / "arm_rig.yml";
    std::ofstream r(in.rig);
    r << "# five points along the arm (paper figure 4)\nname: arm\njoints:\n";
    for (size_t k = 0; k < 5; ++k) {
        r << "  - name: " << names[k] << "\n";
        if (k > 0)
            r << "    parent: " << names[k - 1] << "\n";
        if (k == 2)  // by pixel, a little off the corner's projection
            r << "    pixel: [" << px.x + 0.4 << ", " << px.y - 0.3 << "]\n";
        else
            r << "    uv: [" << in.joint_uv[k].x << ", " << in.joint_uv[k].y << "]\n";
    }
    return in;
}

inline void remove_export_input(const ExportInput& in) {
    std::error_code ec;
    if (!in.tmp.empty())
        fs::remove_all(in.tmp, ec);
}

// Reads a CSV file into rows of fields (no quoting: skincap's CSV files have none).
inline std::vector<std::vector<std::string>> read_csv(const fs::path& file) {
    std::ifstream in(file);
    std::vector<std::vector<std::string>> rows;
    std::string line;
    while (std::getline(in, line)) {
        std::vector<std::string> f;
        size_t a = 0;
        for (size_t b; (b = line.find(',', a)) != std::string::npos; a = b + 1)
            f.push_back(line.substr(a, b - a));
        f.push_back(line.substr(a));
        rows.push_back(f);
    }
    return rows;
}

}  // namespace skincap::test
