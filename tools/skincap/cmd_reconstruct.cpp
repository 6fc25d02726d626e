// SPDX-License-Identifier: Apache-2.0
// `skincap reconstruct`: a take in, one PLY mesh frame per stereo frame out, through the same core
// code the box runs. Frame 0 is the rest pose (or --rest-model loads a saved one).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.hpp"
#include "progress.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/core/io/rest_model_file.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/core/sim/overlay.hpp"
#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/tracker.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct Args {
    std::string take, out, overlay, rest_model;
    double validity_c = 2.5;
    bool affine_search = false;
    double state0_max_error_mm = core::TrackerParams{}.state0_max_error_mm;
    long long frames = -1;
    bool force = false;
};

struct SteadyClock final : core::StageClock {
    int64_t now_ns() override {
        return std::chrono::duration_cast<std::chrono::nanoseconds>(
                   std::chrono::steady_clock::now().time_since_epoch())
            .count();
    }
};

std::string frame_name(const char* prefix, uint64_t i, const char* ext) {
    char b[64];
    std::snprintf(b, sizeof b, "%s%06llu%s", prefix, (unsigned long long)i, ext);
    return b;
}

// A folder that is written whole or not at all: work goes to DIR.partial, renamed at the end.
fs::path start_output(const fs::path& dir, bool force, const char* option) {
    if (fs::exists(dir)) {
        if (!force)
            throw std::runtime_error(std::string(option) + " " + dir.string() +
                                     " exists (use --force)");
        fs::remove_all(dir);
    }
    fs::path partial = dir;
    partial += ".partial";
    fs::remove_all(partial);
    fs::create_directories(partial);
    return partial;
}

int run(const Args& a) {
    auto reader = core::TakeReader::open(a.take);
    if (!reader)
        throw std::runtime_error(reader.error().message);
    const core::TakeReader& take = **reader;
    const auto& calib = take.calibration();
    const size_t n =
        a.frames >= 0 ? std::min<size_t>(size_t(a.frames), take.frame_count()) : take.frame_count();
    if (n == 0)
        throw std::runtime_error(a.take + ": the take has no frames");

    const fs::path out = start_output(a.out, a.force, "--out");
    fs::path overlay;
    if (!a.overlay.empty())
        overlay = start_output(a.overlay, a.force, "--overlay");

    // The rest model: from frame 0, or loaded (a box that restarts resumes without a new rest
    // pose).
    auto f0 = take.read_frame(0);
    if (!f0)
        throw std::runtime_error(f0.error().message);
    core::RestModel rest;
    core::RestDiagnostics diag;
    if (!a.rest_model.empty()) {
        auto r = core::load_rest_model(a.rest_model);
        if (!r)
            throw std::runtime_error(r.error().message);
        rest = std::move(*r);
    } else {
        auto r = core::rest_model_from_images(f0->left, f0->right, calib, take.fabric().square_mm,
                                              {}, {}, &diag);
        if (!r)
            throw std::runtime_error("rest pose (frame 0): " + r.error().message);
        rest = std::move(*r);
        if (auto s = core::close_around(rest, take.fabric().around_squares); !s)
            throw std::runtime_error(a.take + "/fabric.yml: " + s.error().message);
        std::fprintf(stderr,
                     "rest pose: %zu/%zu corners detected, %zu/%zu in the lattices, %zu vertices; "
                     "mu %.2f mm, sigma %.2f mm (fabric %.2f mm squares)\n",
                     diag.corners[0], diag.corners[1], diag.lattice[0], diag.lattice[1],
                     rest.topology->vertex_count(), rest.mu_mm, rest.sigma_mm, rest.square_mm);
    }
    if (auto s = core::save_rest_model(out / "rest_model.yml", rest); !s)
        throw std::runtime_error(s.error().message);
    {
        // The take's name travels with the frames: `skincap export` names its files after it.
        fs::path t = fs::absolute(a.take).lexically_normal();
        if (t.filename().empty())
            t = t.parent_path();
        cv::FileStorage seq((out / "sequence.yml").string(),
                            cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
        seq << "take" << t.filename().string();
        // The trigger's rate, which the sensor timestamps only approximate (median interval).
        std::vector<int64_t> d;
        for (size_t i = 1; take.has_metadata() && i < n; ++i)
            d.push_back(take.meta(i).trigger_ns - take.meta(i - 1).trigger_ns);
        std::sort(d.begin(), d.end());
        if (!d.empty() && d.front() > 0)
            seq << "frame_rate_hz" << 1e9 / double(d[d.size() / 2]);
    }

    core::TrackerParams tp;
    tp.validity_c = a.validity_c;
    tp.affine_search = a.affine_search;
    tp.state0_max_error_mm = a.state0_max_error_mm;
    auto tracker = core::Tracker::create(rest, calib, tp);
    if (!tracker)
        throw std::runtime_error(tracker.error().message);

    std::ofstream report(out / "report.csv");
    report << "frame,vertices,state0,state1,state2,state3,edge_mean_mm,edge_sigma_mm,"
              "newton_iterations";
    for (int s = 0; s < core::kTrackStages; ++s)
        report << "," << core::track_stage_name(core::TrackStage(s)) << "_ns";
    report << "\n";

    SteadyClock clock;
    Progress progress("reconstruct", n);
    std::array<int64_t, core::kTrackStages> stage{}, stage_sum{};
    std::array<uint64_t, core::kVertexStateCount> state_sum{};
    core::MeshFrame mesh;
    cv::Mat bgr;
    // The overlays' growth marks: the previous frame's states (the tracker appends the vertices
    // that join the lattice at the end of its topology) and one row per frame for scripts that pick
    // frames and crops (scripts/growth-picture.sh).
    std::vector<core::VertexState> previous_state;
    core::OverlayOptions ov_opt;
    std::ofstream ov_csv;
    if (!overlay.empty()) {
        ov_csv.open(overlay / "overlays.csv");
        ov_csv << "frame,vertices,joined,back_to_0,state0,state1,state2,state3,"
                  "left_x,left_y,left_w,left_h,right_x,right_y,right_w,right_h,legend_x,legend_y,"
                  "legend_w,legend_h\n";
    }
    for (size_t i = 0; i < n; ++i) {
        auto fr = i == 0 ? std::move(f0) : take.read_frame(i);
        if (!fr)
            throw std::runtime_error("frame " + std::to_string(i) + ": " + fr.error().message);
        const core::PairMeta& meta = take.meta(i);
        const int64_t capture_ns =
            meta.left_ts_ns + int64_t(meta.exposure_us) * 500;  // mid-exposure
        if (auto s = (*tracker)->track(fr->left, fr->right, i, capture_ns, mesh, &clock, &stage);
            !s)
            throw std::runtime_error("frame " + std::to_string(i) + ": " + s.error().message);
        if (auto s = core::write_ply(out / frame_name("frame_", i, ".ply"), mesh); !s)
            throw std::runtime_error(s.error().message);
        const auto& r = mesh.report;
        report << i << "," << mesh.pos_mm.size();
        for (uint32_t c : r.state_counts)
            report << "," << c;
        report << "," << r.edge_mean_mm << "," << r.edge_sigma_mm << "," << r.newton_iterations;
        for (int64_t t : stage)
            report << "," << t;
        report << "\n";
        for (int s = 0; s < core::kTrackStages; ++s)
            stage_sum[size_t(s)] += stage[size_t(s)];
        for (int s = 0; s < core::kVertexStateCount; ++s)
            state_sum[size_t(s)] += r.state_counts[size_t(s)];
        if (!overlay.empty()) {
            const cv::Mat* img[2] = {&fr->left, &fr->right};
            core::overlay_growth(previous_state, mesh.state, i == 0, ov_opt);
            ov_opt.labels = i == 0;
            // Readable after a docs picture scales a crop down: 3 px dots at 900 px wide, more
            // on larger images.
            ov_opt.dot_px = std::max(3.0, fr->left.cols / 300.0);
            ov_opt.legend_text_px = std::max(14, fr->left.cols / 72);
            core::OverlayCounts counts;
            cv::Rect bbox[2], legend;
            for (int v = 0; v < 2; ++v) {
                ov_opt.title = "frame " + std::to_string(i) + (v == 0 ? ", left" : ", right");
                const auto& px = (*tracker)->image_points(v);
                const auto& found = (*tracker)->found(v);
                legend = core::draw_overlay(*img[v], *mesh.topology, px, found, mesh.state, ov_opt,
                                            bgr, &counts);
                std::vector<cv::Point2f> seen;
                for (size_t k = 0; k < std::min(px.size(), found.size()); ++k)
                    if (found[k])
                        seen.push_back(px[k]);
                if (!seen.empty())
                    bbox[v] = cv::boundingRect(seen);
                const fs::path file = overlay / frame_name(v == 0 ? "left_" : "right_", i, ".png");
                if (!cv::imwrite(file.string(), bgr))
                    throw std::runtime_error(file.string() + ": cannot write");
            }
            ov_csv << i << "," << mesh.state.size() << "," << counts.joined << ","
                   << counts.back_to_0;
            for (uint32_t c : counts.state)
                ov_csv << "," << c;
            for (const cv::Rect& b : {bbox[0], bbox[1], legend})
                ov_csv << "," << b.x << "," << b.y << "," << b.width << "," << b.height;
            ov_csv << "\n";
            previous_state = mesh.state;
        }
        progress.update(i + 1, std::to_string(r.state_counts[0]) + "/" +
                                   std::to_string(mesh.pos_mm.size()) + " in state 0");
    }
    progress.finish();
    report.close();
    if (!report)
        throw std::runtime_error((out / "report.csv").string() + ": write failed");
    if (ov_csv.is_open()) {
        ov_csv.close();
        if (!ov_csv)
            throw std::runtime_error((overlay / "overlays.csv").string() + ": write failed");
    }
    fs::rename(out, a.out);
    if (!overlay.empty())
        fs::rename(overlay, a.overlay);

    const double frames = double(n);
    std::printf("reconstructed %zu frames of %s in %.1f s\n", n, a.take.c_str(),
                progress.seconds());
    std::printf(
        "vertices: %zu at the end (%zu at rest); mean per frame: state0 %.1f, state1 %.1f, "
        "state2 %.1f, state3 %.1f\n",
        mesh.pos_mm.size(), rest.topology->vertex_count(), double(state_sum[0]) / frames,
        double(state_sum[1]) / frames, double(state_sum[2]) / frames,
        double(state_sum[3]) / frames);
    std::printf(
        "rest statistics: mu %.3f mm, sigma %.3f mm (criterion uses sigma %.3f mm, c %.2f)\n",
        rest.mu_mm, rest.sigma_mm, (*tracker)->sigma_mm(), a.validity_c);
    std::printf("ms per frame:");
    for (int s = 0; s < core::kTrackStages; ++s)
        std::printf(" %s %.3f", core::track_stage_name(core::TrackStage(s)),
                    double(stage_sum[size_t(s)]) / frames / 1e6);
    std::printf("\nmesh frames: %s\n", fs::absolute(a.out).string().c_str());
    if (!a.overlay.empty())
        std::printf("overlays: %s\n", fs::absolute(a.overlay).string().c_str());
    return 0;
}

}  // namespace

Command register_reconstruct(CLI::App& app) {
    auto args = std::make_shared<Args>();
    CLI::App* sub =
        app.add_subcommand("reconstruct", "Track and reconstruct a take into PLY mesh frames");
    sub->add_option("--take", args->take, "Take folder (docs/take-format.md)")->required();
    sub->add_option("--out", args->out,
                    "Output folder for frame_NNNNNN.ply, report.csv, rest_model.yml, sequence.yml")
        ->required();
    sub->add_option("--overlay", args->overlay,
                    "Also write each view with the tracked corners drawn (left_/right_NNNNNN.png: "
                    "states, corners that joined the lattice, a legend) and overlays.csv");
    sub->add_option("--rest-model", args->rest_model,
                    "Use this saved rest model instead of frame 0");
    sub->add_option("--validity-c", args->validity_c, "Validity criterion's c (paper eq. 1)")
        ->check(number_above_zero(false, ""));
    sub->add_option("--frames", args->frames, "Only the first N frames")
        ->check(number_above_zero(true, ""));
    sub->add_flag("--affine-search", args->affine_search,
                  "Look for corners at 55-80 degrees, whose squares the image squeezes, with the "
                  "search adapted to the foreshortening (more of a turning sleeve's edge, less "
                  "precise there; TrackerParams::affine_search)");
    sub->add_option("--state0-max-error", args->state0_max_error_mm,
                    "A corner triangulated in both views whose predicted error is above this goes "
                    "out in state 1 (measured, reduced precision) instead of state 0; 0: never "
                    "[mm] (TrackerParams::state0_max_error_mm)")
        ->check(number_above_zero(true, " [mm]"))
        ->capture_default_str();
    sub->add_flag("--force", args->force, "Replace existing output folders");
    return {sub, [args] { return run(*args); }};
}

}  // namespace skincap::tools
