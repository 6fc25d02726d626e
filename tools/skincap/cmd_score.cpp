// SPDX-License-Identifier: Apache-2.0
// `skincap score`: accuracy of a reconstruction (PLY frames) against a simulated take's ground
// truth: per state RMSE and maximum error, coverage, identity errors.
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "progress.hpp"
#include "skincap/core/io/file.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/core/sim/scoring.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct Args {
    std::string take, recon, misses, errors;
    double max_rmse_mm = -1, min_coverage = -1;
};

// One row per corner seen in both views (within 75 degrees) and not reported in a frame; written
// whole or not at all (core::write_file_atomically).
void write_misses(const std::string& path, const std::vector<core::ScoreMiss>& misses) {
    std::string csv = "frame,u,v,angle_deg,state\n";
    char row[96];
    for (const core::ScoreMiss& m : misses) {
        std::snprintf(row, sizeof row, "%llu,%d,%d,%.2f,%d\n", (unsigned long long)m.frame, m.u,
                      m.v, m.angle_deg, int(m.state));
        csv += row;
    }
    if (auto st = core::write_file_atomically(path, csv); !st)
        throw std::runtime_error(path + ": cannot write the misses file: " + st.error().message);
    std::printf("misses: %zu corner-frames seen in both views and not reported, in %s\n",
                misses.size(), path.c_str());
}

// One row per measured vertex (state 0 or 1) standing for a truth corner; written whole or not at
// all.
void write_errors(const std::string& path, const std::vector<core::ScoreError>& errors) {
    std::string csv =
        "frame,u,v,model_u,model_v,angle_left_deg,angle_right_deg,seen,state,error_mm\n";
    char row[128];
    for (const core::ScoreError& e : errors) {
        std::snprintf(row, sizeof row, "%llu,%d,%d,%d,%d,%.2f,%.2f,%d,%d,%.4f\n",
                      (unsigned long long)e.frame, e.u, e.v, e.model_u, e.model_v, e.angle_deg[0],
                      e.angle_deg[1], int(e.seen), int(e.state), e.error_mm);
        csv += row;
    }
    if (auto st = core::write_file_atomically(path, csv); !st)
        throw std::runtime_error(path + ": cannot write the errors file: " + st.error().message);
    std::printf("errors: %zu measured vertex-frames, in %s\n", errors.size(), path.c_str());
}

int run(const Args& a) {
    auto reader = core::TakeReader::open(a.take);
    if (!reader)
        throw std::runtime_error(reader.error().message);
    const core::TakeReader& take = **reader;
    if (!take.has_ground_truth())
        throw std::runtime_error(a.take + ": the take has no gt/ folder to score against");
    core::ScorerOptions options;
    options.around_squares = take.fabric().around_squares;  // a closed sleeve: v wraps
    options.keep_misses = !a.misses.empty();
    options.keep_errors = !a.errors.empty();
    core::Scorer scorer(options);
    Progress progress("score", take.frame_count());
    size_t i = 0;
    for (; i < take.frame_count(); ++i) {
        char name[64];
        std::snprintf(name, sizeof name, "frame_%06zu.ply", i);
        const fs::path file = fs::path(a.recon) / name;
        if (!fs::exists(file))
            break;  // a reconstruction of the first N frames scores those
        auto mesh = core::read_ply(file);
        if (!mesh)
            throw std::runtime_error(mesh.error().message);
        auto gt = take.read_ground_truth(i);
        if (!gt)
            throw std::runtime_error(gt.error().message);
        if (i == 0) {
            if (auto s = scorer.begin(*mesh, *gt); !s)
                throw std::runtime_error(s.error().message);
        } else {
            scorer.add(*mesh, *gt);
        }
        progress.update(i + 1);
    }
    progress.finish();
    if (i == 0)
        throw std::runtime_error(a.recon + ": no frame_000000.ply");
    const core::ScoreSummary s = scorer.summary();
    std::printf("scored %llu frames of %s\n", (unsigned long long)s.frames, a.recon.c_str());
    if (options.around_squares > 0)
        std::printf("closed sleeve: %d squares around (the truth's v taken modulo %d)\n",
                    options.around_squares, options.around_squares);
    std::printf("%-14s %12s %10s %10s %10s\n", "state", "vertex-frames", "RMSE mm", "mean mm",
                "max mm");
    const char* names[] = {"0 two views", "1 one view", "2 interpolated", "3 lost"};
    for (int k = 0; k < core::kVertexStateCount; ++k) {
        const auto& st = s.state[size_t(k)];
        std::printf("%-14s %12llu %10.4f %10.4f %10.4f\n", names[k], (unsigned long long)st.count,
                    st.rmse_mm, st.mean_mm, st.max_mm);
    }
    std::printf(
        "coverage: %.4f (%llu of %llu corner-frames visible in both views and known to the model "
        "in state 0)\n",
        s.coverage(), (unsigned long long)s.visible_known_state0,
        (unsigned long long)s.visible_known);
    std::printf(
        "re-acquisition: %llu corners back in state 0, mean delay %.2f frames, max %llu, longest "
        "absence %llu frames; %llu hidden again first, %llu still waiting\n",
        (unsigned long long)s.reacquired, s.reacq_delay_mean(),
        (unsigned long long)s.reacq_delay_max, (unsigned long long)s.reacq_longest_hidden,
        (unsigned long long)s.reacq_abandoned, (unsigned long long)s.reacq_pending);
    std::printf("identity errors: %llu vertex-frames, %llu vertices; unmapped vertices: %llu\n",
                (unsigned long long)s.identity_errors, (unsigned long long)s.identity_vertices,
                (unsigned long long)s.unmapped_vertices);
    // Coverage by viewing angle (the larger of the two views) over every corner the geometry
    // shows in both views, known to the model or not; reported = state 0 or 1.
    static const char* const kBinNames[core::ScoreSummary::kAngleBins] = {"<=45", "45-60", "60-70",
                                                                          "70-75", "<=60"};
    for (int b = 0; b < core::ScoreSummary::kAngleBins; ++b) {
        const core::AngleBin& bin = s.by_angle[size_t(b)];
        std::printf(
            "angle %s: visible %llu reported %.4f worst %.4f rmse_mm %.4f state0 %.4f "
            "worst_frame %llu whole_x %.4f reported_of_whole_x %.4f\n",
            kBinNames[b], (unsigned long long)bin.visible, bin.mean_share(), bin.worst,
            bin.rmse_mm(), bin.state0_share(), (unsigned long long)bin.worst_frame,
            bin.whole_x_share(), bin.whole_x_reported_share());
    }
    std::printf("join delay: corners %llu mean %.3f max %llu never %llu\n",
                (unsigned long long)s.join_corners, s.join_delay_mean(),
                (unsigned long long)s.join_delay_max, (unsigned long long)s.join_never);
    // The estimates' error by the viewing angle of the corner they stand for, seen or not.
    static const char* const kEstimateBinNames[core::ScoreSummary::kEstimateBins] = {
        "<=60", "60-75", ">75"};
    for (int b = 0; b < core::ScoreSummary::kEstimateBins; ++b) {
        const core::EstimateBin& eb = s.estimates_by_angle[size_t(b)];
        std::printf("estimates %s: state1 %llu rmse_mm %.4f state2 %llu rmse_mm %.4f\n",
                    kEstimateBinNames[b], (unsigned long long)eb.count[0], eb.rmse_mm(1),
                    (unsigned long long)eb.count[1], eb.rmse_mm(2));
    }
    if (!a.misses.empty())
        write_misses(a.misses, scorer.misses());
    if (!a.errors.empty())
        write_errors(a.errors, scorer.errors());
    int rc = 0;
    if (a.max_rmse_mm >= 0 && s.state[0].rmse_mm > a.max_rmse_mm) {
        std::fprintf(stderr, "skincap score: state-0 RMSE %.4f mm above --max-rmse %.4f\n",
                     s.state[0].rmse_mm, a.max_rmse_mm);
        rc = 3;
    }
    if (a.min_coverage >= 0 && s.coverage() < a.min_coverage) {
        std::fprintf(stderr, "skincap score: coverage %.4f below --min-coverage %.4f\n",
                     s.coverage(), a.min_coverage);
        rc = 3;
    }
    return rc;
}

}  // namespace

Command register_score(CLI::App& app) {
    auto args = std::make_shared<Args>();
    CLI::App* sub = app.add_subcommand(
        "score", "Score a reconstruction against a simulated take's ground truth");
    sub->add_option("--take", args->take, "Take folder with gt/")->required();
    sub->add_option("--recon", args->recon,
                    "Folder of frame_NNNNNN.ply (skincap reconstruct or recv)")
        ->required();
    sub->add_option("--max-rmse", args->max_rmse_mm,
                    "Exit 3 if the state-0 RMSE exceeds this [mm]");
    sub->add_option("--min-coverage", args->min_coverage,
                    "Exit 3 if coverage is below this fraction");
    sub->add_option("--misses", args->misses,
                    "Write a CSV of every corner seen in both views (within 75 degrees) that was "
                    "not reported: frame,u,v,angle_deg,state");
    sub->add_option("--errors", args->errors,
                    "Write a CSV of every measured vertex (state 0 or 1) with its error: "
                    "frame,u,v,model_u,model_v,angle_left_deg,angle_right_deg,seen,state,error_mm");
    return {sub, [args] { return run(*args); }};
}

}  // namespace skincap::tools
