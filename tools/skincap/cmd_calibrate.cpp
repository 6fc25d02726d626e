// SPDX-License-Identifier: Apache-2.0
// `skincap calibrate`: stereo calibration from chessboard image pairs, written as a take's
// calib.yml. The computation is skincap::core::calibrate_stereo_from_corners; this file expands the
// globs, pairs the files, prints progress and the report.
#include <glob.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <regex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "commands.hpp"
#include "skincap/core/base/calibration.hpp"
#include "skincap/core/io/calibration_file.hpp"
#include "skincap/core/track/stereo_calibration.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct CalibrateArgs {
    std::string left_glob, right_glob;
    std::string board;
    double square_mm = 0.0;
    std::string out;
    bool force = false;
};

// Board "WxH" (inner corners, each at least 2); an empty size when malformed.
cv::Size parse_board(const std::string& text) {
    static const std::regex re(R"(^\s*([0-9]{1,4})\s*[xX]\s*([0-9]{1,4})\s*$)");
    std::smatch m;
    if (!std::regex_match(text, m, re))
        return {};
    const cv::Size board(std::stoi(m[1].str()), std::stoi(m[2].str()));
    if (board.width < 2 || board.height < 2)
        return {};
    return board;
}

// The files a shell pattern matches, sorted by name (glob(3) sorts by the locale's collation; the
// explicit sort makes the order byte-wise whatever the locale).
std::vector<fs::path> expand_glob(const std::string& pattern, const char* option) {
    glob_t g{};
    const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
    std::vector<std::string> names;
    if (rc == 0)
        names.assign(g.gl_pathv, g.gl_pathv + g.gl_pathc);
    ::globfree(&g);
    if (rc == GLOB_NOMATCH || (rc == 0 && names.empty()))
        throw std::runtime_error(std::string("no files match ") + option + " '" + pattern + "'");
    if (rc != 0)
        throw std::runtime_error(std::string("cannot expand ") + option + " '" + pattern + "' (" +
                                 (rc == GLOB_NOSPACE ? "out of memory" : "read error") + ")");
    std::sort(names.begin(), names.end());
    return {names.begin(), names.end()};
}

int run_calibrate(const CalibrateArgs& args) {
    const cv::Size board = parse_board(args.board);
    if (board.empty())  // the option's check already refused it; kept for direct callers
        throw std::runtime_error("--board must be WxH inner corners, e.g. 9x6, got '" + args.board +
                                 "'");
    const fs::path out = args.out;
    std::error_code ec;
    // Refuse before the long computation, not after it.
    if (fs::exists(fs::symlink_status(out, ec)) && !args.force)
        throw std::runtime_error("refusing to overwrite " + out.string() + " (use --force)");
    if (out.has_parent_path() && !fs::is_directory(out.parent_path(), ec))
        throw std::runtime_error("output folder " + out.parent_path().string() + " does not exist");

    const std::vector<fs::path> lefts = expand_glob(args.left_glob, "--left");
    const std::vector<fs::path> rights = expand_glob(args.right_glob, "--right");
    if (lefts.size() != rights.size())
        throw std::runtime_error("--left matches " + std::to_string(lefts.size()) +
                                 " files but --right matches " + std::to_string(rights.size()) +
                                 " (pairs are made in sorted order: the counts must be equal)");

    // Detect pair by pair so that only the corners are kept, not every image.
    const core::StereoCalibrationOptions options;
    std::vector<core::PairCorners> corners;
    corners.reserve(lefts.size());
    const std::size_t n = lefts.size();
    for (std::size_t i = 0; i < n; ++i) {
        auto images = core::load_image_pair(lefts[i], rights[i]);
        if (!images)
            throw std::runtime_error(images.error().message);
        auto pc = core::find_pair_corners(*images, board, options);
        if (!pc)
            throw std::runtime_error(pc.error().message);
        std::string status = "found";
        if (!pc->found()) {
            status = "board not found in ";
            if (!pc->found_left)
                status += pc->left_name;
            if (!pc->found_left && !pc->found_right)
                status += " and ";
            if (!pc->found_right)
                status += pc->right_name;
            status += ": pair rejected";
        }
        std::printf("pair %zu/%zu %s %s: %s\n", i + 1, n, pc->left_name.c_str(),
                    pc->right_name.c_str(), status.c_str());
        std::fflush(stdout);
        corners.push_back(std::move(*pc));
    }

    auto result = core::calibrate_stereo_from_corners(corners, board, args.square_mm, options);
    if (!result)
        throw std::runtime_error(result.error().message);
    const core::StereoCalibrationReport& rep = result->report;
    const core::StereoCalibration& calib = result->calib;

    std::printf("per-pair RMS reprojection error (both views) [px]:\n");
    for (const auto& p : rep.pairs)
        std::printf("  %s %s: %.3f\n", p.left_name.c_str(), p.right_name.c_str(), p.rms_px);
    for (const auto& r : rep.rejected)
        std::printf("  %s %s: rejected (%s)\n", r.left_name.c_str(), r.right_name.c_str(),
                    r.reason.c_str());
    std::printf("left camera RMS: %.3f px\n", rep.left_rms_px);
    std::printf("right camera RMS: %.3f px\n", rep.right_rms_px);
    std::printf("stereo RMS: %.3f px (%zu of %zu pairs used)\n", rep.stereo_rms_px,
                rep.pairs.size(), n);
    std::printf("baseline: %.2f mm (T = [%.2f, %.2f, %.2f] mm)\n", cv::norm(calib.T_mm),
                calib.T_mm[0], calib.T_mm[1], calib.T_mm[2]);

    if (auto s = core::write_calibration(out, calib); !s)
        throw std::runtime_error(s.error().message);
    std::printf("wrote %s\n", out.string().c_str());
    return 0;
}

}  // namespace

Command register_calibrate(CLI::App& app) {
    auto args = std::make_shared<CalibrateArgs>();
    CLI::App* sub = app.add_subcommand(
        "calibrate", "Stereo calibration from chessboard image pairs; writes a take's calib.yml");
    sub->add_option(
           "--left", args->left_glob,
           "Left images, a quoted shell pattern (e.g. 'left*.jpg'); paired in sorted order")
        ->required();
    sub->add_option("--right", args->right_glob, "Right images, a quoted shell pattern")
        ->required();
    sub->add_option("--board", args->board, "Inner corners of the chessboard, WxH")
        ->required()
        ->check(CLI::Validator(
            [](std::string& v) {
                return parse_board(v).empty()
                           ? "must be WxH inner corners, each at least 2, e.g. 9x6; got '" + v + "'"
                           : std::string();
            },
            "WxH", "board"));
    sub->add_option("--square", args->square_mm,
                    "Side of a chessboard square [mm]; T in calib.yml is in this unit")
        ->required()
        ->check(number_above_zero(false, " [mm]"));
    sub->add_option("--out", args->out, "Output calib.yml")->required();
    sub->add_flag("--force", args->force, "Overwrite --out if it exists");
    return Command{sub, [args] { return run_calibrate(*args); }};
}

}  // namespace skincap::tools
