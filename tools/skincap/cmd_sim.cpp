// SPDX-License-Identifier: Apache-2.0
// `skincap sim`: writes a simulated take. The suit scene (core::SuitScene) is seen by the sim rig
// (hal::sim: trigger -> two cameras), frames are paired by hal::PairedCapture exactly as on the
// box, and every pair goes to core::TakeWriter with its metadata and the scene's ground truth at
// mid-exposure. Timestamps in the take count from the first trigger slot (scene time).
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "progress.hpp"
#include "skincap/core/io/take.hpp"
#include "skincap/core/sim/scene.hpp"
#include "skincap/hal/clock.hpp"
#include "skincap/hal/paired_capture.hpp"
#include "skincap/hal/sim/scene_source.hpp"
#include "skincap/hal/sim/sim_board.hpp"
#include "skincap/hal/sim/sim_clock.hpp"
#include "skincap/hal/sim/sim_rig.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct SimArgs {
    std::string scenario;
    int64_t frames = 0;
    uint64_t seed = 1;
    std::string out;
    double fps = 60.0;
    double square_mm = 20.0;
    uint32_t exposure_us = 4000;
    bool realtime = false;
    // Faults, for developers of the pairing and the tools downstream.
    uint32_t drop_every = 0;
    double drop_prob = 0.0;
    uint32_t stall_left = 0;
    uint32_t late_every = 0;
    double jitter_us = 0.0;
    double miss_prob = 0.0;
};

// The same sim-board configuration as skincapd's (hal::sim::sim_rig_config), stepped: frames are
// handed over at their pulse (readout_ns -1).
hal::sim::SimBoardConfig board_config(const SimArgs& a, core::Scenario scenario) {
    hal::sim::SimBoardConfig c;
    c.scenario = scenario;
    c.seed = a.seed;
    c.square_mm = a.square_mm;
    c.rate_hz = a.fps;
    c.exposure_us = a.exposure_us;
    c.buffers = 8;
    c.pulses = static_cast<uint64_t>(a.frames);
    c.faults.drop_probability = a.drop_prob;
    c.faults.drop_every = a.drop_every;
    if (a.stall_left > 0) {
        c.faults.stall_left_at = static_cast<uint32_t>(c.pulses / 3);
        c.faults.stall_frames = a.stall_left;
    }
    c.faults.late_every = a.late_every;
    c.faults.jitter_us = a.jitter_us;
    c.faults.miss_probability = a.miss_prob;
    return c;
}

// stress.yml: the stress scenario's drawn parameters (docs/take-format.md), beside take.yml.
void write_stress_yml(const fs::path& file, const core::StressParams& p, double roll_span_deg) {
    std::FILE* f = std::fopen(file.c_str(), "w");
    if (f == nullptr) {
        throw std::runtime_error(file.string() + ": cannot write");
    }
    const auto pair = [&](const char* key, const std::array<double, 2>& v) {
        std::fprintf(f, "%s: [%.9g, %.9g]\n", key, v[0], v[1]);
    };
    const auto vec3 = [&](const char* key, const cv::Vec3d& v) {
        std::fprintf(f, "%s: [%.9g, %.9g, %.9g]\n", key, v[0], v[1], v[2]);
    };
    std::fprintf(
        f,
        "%%YAML:1.0\n---\n# skincap sim --scenario stress: the parameters drawn from the seed\n");
    std::fprintf(f, "seed: %llu\n", (unsigned long long)p.seed);
    std::fprintf(f, "square_mm: %.9g\n", p.square_mm);
    std::fprintf(f, "image_width: %d\nimage_height: %d\n", p.image_size.width, p.image_size.height);
    std::fprintf(f, "distance_mm: %.9g\n", p.distance_mm);
    std::fprintf(f, "blur_sigma_px: %.9g\nnoise_sigma: %.9g\n", p.blur_sigma_px, p.noise_sigma);
    pair("k1", p.k1);
    pair("k2", p.k2);
    pair("p1", p.p1);
    pair("p2", p.p2);
    vec3("lamp_rig_mm", p.lamp_rig_mm);
    pair("ramp_min", p.ramp_min);
    pair("ramp_angle_rad", p.ramp_angle_rad);
    pair("roll_amp_deg", p.roll_amp_deg);
    pair("roll_period_s", p.roll_period_s);
    pair("roll_phase_rad", p.roll_phase_rad);
    std::fprintf(f, "max_roll_deg_per_frame: %.9g\n", p.max_roll_deg_per_frame);
    std::fprintf(f, "roll_span_deg: %.9g\n", roll_span_deg);
    std::fprintf(f, "flex_deg: %.9g\nflex_period_s: %.9g\nflex_phase_rad: %.9g\n", p.flex_deg,
                 p.flex_period_s, p.flex_phase_rad);
    vec3("shift_amp_mm", p.shift_amp_mm);
    vec3("shift_period_s", p.shift_period_s);
    vec3("shift_phase_rad", p.shift_phase_rad);
    std::fprintf(f, "max_shift_px_per_frame: %.9g\n", p.max_shift_px_per_frame);
    std::fprintf(f, "occluder_start_s: %.9g\noccluder_duration_s: %.9g\n", p.occluder_start_s,
                 p.occluder_duration_s);
    std::fprintf(f, "occluder_depth_mm: %.9g\noccluder_y_mm: %.9g\noccluder_direction: %d\n",
                 p.occluder_depth_mm, p.occluder_y_mm, p.occluder_direction);
    const bool ok = std::ferror(f) == 0;
    if (std::fclose(f) != 0 || !ok) {
        throw std::runtime_error(file.string() + ": write failed");
    }
}

// The roll's span (max - min) over the take's frames [deg].
double roll_span_deg(const core::StressParams& p, int64_t frames, double fps) {
    double lo = 0, hi = 0;
    for (int64_t k = 0; k < frames && k < 1'000'000; ++k) {
        const double r = core::stress_roll_deg(p, static_cast<double>(k) / fps);
        lo = std::min(lo, r);
        hi = std::max(hi, r);
    }
    return hi - lo;
}

void check(const Status& st, const std::string& what) {
    if (!st) {
        throw std::runtime_error(what + ": " + st.error().message);
    }
}

int run_sim(const SimArgs& a) {
    const auto scenario = core::scenario_from_name(a.scenario);
    if (!scenario) {  // the option's check already refused it; kept for direct callers
        throw std::runtime_error("--scenario: unknown scenario '" + a.scenario + "'");
    }
    if (a.jitter_us * 2e3 >= 1e9 / a.fps) {
        throw std::runtime_error("--jitter-us must be below half the trigger period");
    }
    const hal::sim::SimBoardConfig board = board_config(a, *scenario);
    auto scene = core::SuitScene::create(hal::sim::sim_scene_config(board));
    if (!scene) {
        throw std::runtime_error("scene: " + scene.error().message);
    }
    auto writer = core::TakeWriter::create(a.out, scene->calibration(), scene->fabric());
    if (!writer) {
        throw std::runtime_error(writer.error().message);
    }
    const auto stress = scene->stress_params();
    double stress_roll_span = 0;
    if (stress) {
        // Into the unfinished take: finish() renames the folder with it.
        stress_roll_span = roll_span_deg(*stress, a.frames, a.fps);
        write_stress_yml(fs::path(a.out + ".partial") / "stress.yml", *stress, stress_roll_span);
    }

    hal::SystemClock wall;
    hal::sim::SimClock virtual_time(0);
    hal::Clock& clock = a.realtime ? static_cast<hal::Clock&>(wall) : virtual_time;
    hal::sim::SuitSceneSource source(*scene);
    auto rig = hal::sim::SimRig::create(hal::sim::sim_rig_config(board, scene->config().image_size),
                                        source, clock);
    if (!rig) {
        throw std::runtime_error("sim rig: " + rig.error().message);
    }
    auto capture =
        hal::PairedCapture::create((*rig)->cameras(), (*rig)->trigger(),
                                   hal::live_pairing_config(a.fps, hal::PairingMode::settled));
    if (!capture) {
        throw std::runtime_error("pairing: " + capture.error().message);
    }
    auto& sim = **rig;
    auto& cap = **capture;

    const auto total = static_cast<uint64_t>(a.frames);
    Progress progress("sim: frames", total);
    const bool tty = ::isatty(STDERR_FILENO) == 1;
    auto last_draw = std::chrono::steady_clock::now();
    const auto draw = [&](bool force) {
        // A terminal line is redrawn at most 10 times a second; a log gets Progress's tenths.
        const auto now = std::chrono::steady_clock::now();
        if (force || !tty || now - last_draw > std::chrono::milliseconds(100)) {
            last_draw = now;
            const double s = progress.seconds();
            const uint64_t pairs = (*writer)->frames_written();
            char extra[64];
            std::snprintf(extra, sizeof extra, "pairs %llu (%.1f/s)", (unsigned long long)pairs,
                          s > 0 ? double(pairs) / s : 0.0);
            progress.update(sim.trigger().slots(), extra);
        }
    };

    if (a.realtime) {
        // The renderer's first call sets itself up (hundreds of ms): not on the live clock.
        cv::Mat warm;
        scene->render(0, 0, 0, warm);
    }
    const int64_t epoch = [&] {
        check(sim.start(a.realtime ? hal::sim::RunMode::live : hal::sim::RunMode::stepped),
              "sim rig");
        return sim.scene_epoch_ns();
    }();
    const auto write_ready = [&] {
        while (auto p = cap.pop_pair()) {
            core::PairMeta m;
            m.index = (*writer)->frames_written();
            m.trigger_seq = p->trigger_seq;
            m.trigger_ns = p->trigger_ns - epoch;
            m.left_ts_ns = p->left.timestamp_ns() - epoch;
            m.right_ts_ns = p->right.timestamp_ns() - epoch;
            m.left_seq = p->left.sequence();
            m.right_seq = p->right.sequence();
            m.exposure_us = p->left.exposure_us();
            // The truth of the instant the left image shows: mid-exposure.
            const auto gt = scene->ground_truth(m.left_ts_ns + int64_t{m.exposure_us} * 500);
            check((*writer)->write_frame(m, p->left.image(), p->right.image(), &gt), "take");
        }  // the pair's buffers go back to the cameras here
    };

    if (a.realtime) {
        // The trigger's thread drives pulses and renders; this thread pairs and writes.
        while (sim.trigger().running()) {
            check(cap.poll(50'000'000), "capture");
            write_ready();
            draw(false);
        }
        check(sim.trigger().stop_pulses(), "trigger");
    } else {
        for (uint64_t k = 0; k < total; ++k) {
            check(sim.step(), "trigger");
            check(cap.poll(0), "capture");
            write_ready();
            draw(false);
        }
    }
    check(cap.poll(0), "capture");  // what the last pulse produced
    cap.flush();
    write_ready();
    if (tty) {
        draw(true);  // the final count on the redrawn line (a log already has its 100% line)
    }
    progress.finish();
    const auto left = sim.camera(0).counters(), right = sim.camera(1).counters();
    const auto trig = sim.trigger().counters();
    const auto pc = cap.counters();
    check(sim.stop(), "sim rig");
    check((*writer)->finish(), "take");

    std::printf(
        "skincap sim: %s, %llu frames -> %llu pairs in %.1f s, wrote %s\n"
        "  drops: left %llu, right %llu (no buffer %llu, stalled %llu), trigger missed %llu; "
        "pairing: missing left %llu, right %llu, both %llu, late %llu, unmatched %llu\n",
        a.scenario.c_str(), (unsigned long long)total, (unsigned long long)pc.pairs,
        progress.seconds(), a.out.c_str(), (unsigned long long)left.dropped_other,
        (unsigned long long)right.dropped_other,
        (unsigned long long)(left.dropped_no_buffer + right.dropped_no_buffer),
        (unsigned long long)(left.missed_triggers + right.missed_triggers),
        (unsigned long long)trig.missed_slots, (unsigned long long)pc.dropped_missing_left,
        (unsigned long long)pc.dropped_missing_right, (unsigned long long)pc.dropped_missing_both,
        (unsigned long long)pc.late, (unsigned long long)pc.unmatched_frames);
    if (stress) {
        const core::StressParams& p = *stress;
        std::printf(
            "  stress seed %llu: square %.2f mm, %dx%d, distance %.3f m, k1 %.3f/%.3f, blur %.2f "
            "px, "
            "noise %.2f, roll <= %.2f deg/frame (span %.0f deg), flex %.0f deg, shift <= %.1f "
            "px/frame, occluder %.2f-%.2f s\n",
            (unsigned long long)p.seed, p.square_mm, p.image_size.width, p.image_size.height,
            p.distance_mm * 1e-3, p.k1[0], p.k1[1], p.blur_sigma_px, p.noise_sigma,
            p.max_roll_deg_per_frame, stress_roll_span, p.flex_deg, p.max_shift_px_per_frame,
            p.occluder_start_s, p.occluder_start_s + p.occluder_duration_s);
    }
    return 0;
}

}  // namespace

Command register_sim(CLI::App& app) {
    auto args = std::make_shared<SimArgs>();
    CLI::App* cmd = app.add_subcommand("sim", "Write a simulated take of the suit scene");
    std::string names;
    for (const auto& n : core::scenario_names()) {
        names += (names.empty() ? "" : ", ") + n;
    }
    cmd->add_option("--scenario", args->scenario,
                    "Scene motion: " + names +
                        " (stress: every scene parameter drawn from --seed, listed in the take's "
                        "stress.yml; it overrides --square-mm)")
        ->required()
        ->check(CLI::IsMember(core::scenario_names()));
    cmd->add_option("--frames", args->frames, "Trigger pulses to simulate (pairs <= frames)")
        ->required()
        ->check(CLI::Range(int64_t{1}, int64_t{1'000'000'000}));
    cmd->add_option("--seed", args->seed, "Seed of the scene and of every injected fault")
        ->capture_default_str();
    cmd->add_option("--out", args->out, "Take folder to create (must not exist)")
        ->required()
        ->check(CLI::Validator(
            [](std::string& dir) -> std::string {
                std::error_code ec;
                for (const std::string& p : {dir, dir + ".partial"}) {
                    if (fs::exists(fs::symlink_status(p, ec))) {
                        return p + " already exists (a take is never overwritten)";
                    }
                }
                return {};
            },
            "NEW_DIR"));
    cmd->add_option("--fps", args->fps, "Trigger rate [Hz]")
        ->capture_default_str()
        ->check(CLI::Range(1.0, 1000.0));
    cmd->add_option("--square-mm", args->square_mm,
                    "Checker square at rest [mm] (ignored by --scenario stress: drawn, 15-25 mm)")
        ->capture_default_str()
        ->check(CLI::Range(0.1, 1000.0));
    cmd->add_option("--exposure-us", args->exposure_us, "Trigger pulse width = exposure [us]")
        ->capture_default_str()
        ->check(CLI::Range(1u, 100'000u));
    cmd->add_flag("--realtime", args->realtime,
                  "Run the live rig on the wall clock at --fps (default: virtual time, as fast "
                  "as possible and deterministic)");
    auto* faults = "Faults";
    cmd->add_option("--drop-every", args->drop_every,
                    "Each camera loses every N-th frame (the right one offset by N/2)")
        ->group(faults);
    cmd->add_option("--drop-prob", args->drop_prob, "Each camera loses a frame with probability P")
        ->check(CLI::Range(0.0, 1.0))
        ->group(faults);
    cmd->add_option("--stall-left", args->stall_left,
                    "The left camera ignores N triggers, a third into the take")
        ->group(faults);
    cmd->add_option("--late-every", args->late_every,
                    "The right camera delivers every N-th frame 1.5 periods late")
        ->group(faults);
    cmd->add_option("--jitter-us", args->jitter_us, "Trigger edge jitter, uniform +- [us]")
        ->check(CLI::Range(0.0, 1e6))
        ->group(faults);
    cmd->add_option("--miss-prob", args->miss_prob, "The trigger skips a pulse with probability P")
        ->check(CLI::Range(0.0, 1.0))
        ->group(faults);
    return Command{cmd, [args] { return run_sim(*args); }};
}

}  // namespace skincap::tools
