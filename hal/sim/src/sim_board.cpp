// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/sim/sim_board.hpp"

#include "skincap/hal/paired_capture.hpp"

namespace skincap::hal::sim {
namespace {

// Pulses offset, offset + n, ... below total.
std::vector<uint64_t> every(uint32_t n, uint64_t offset, uint64_t total) {
    std::vector<uint64_t> out;
    for (uint64_t k = offset; n > 0 && k < total; k += n)
        out.push_back(k);
    return out;
}

}  // namespace

core::SceneConfig sim_scene_config(const SimBoardConfig& config) {
    core::SceneConfig sc;
    sc.scenario = config.scenario;
    sc.seed = config.seed;
    sc.square_mm = config.square_mm;
    return sc;
}

SimRigConfig sim_rig_config(const SimBoardConfig& config, cv::Size image_size) {
    SimRigConfig c;
    c.mode.size_px = image_size;
    c.mode.exposure_us = config.exposure_us;
    c.mode.buffer_count = config.buffers;
    c.train = PulseTrain{config.rate_hz, config.exposure_us, config.pulses};
    const auto& f = config.faults;
    c.trigger.faults.seed = config.seed;
    c.trigger.faults.jitter_ns = int64_t(f.jitter_us * 1000.0);
    c.trigger.faults.miss_probability = f.miss_probability;
    const uint64_t total = config.pulses;
    for (int v = 0; v < 2; ++v) {
        auto& cam = v == 0 ? c.left : c.right;
        cam.latency_ns = kTriggerToTimestampNs;
        cam.readout_ns = config.readout_ns;
        cam.timestamp_jitter_ns = 20'000;
        cam.faults.seed = config.seed * 2 + uint64_t(v) + 1;
        cam.faults.drop_probability = f.drop_probability;
        // Each camera drops every n-th frame, the right half a cycle later, so both sides show.
        if (f.drop_every > 0)
            cam.faults.drop_triggers =
                every(f.drop_every, f.drop_every - 1 + (v == 0 ? 0 : f.drop_every / 2), total);
    }
    if (f.stall_frames > 0) {
        c.left.faults.stall_at_trigger = f.stall_left_at;
        c.left.faults.stall_triggers = f.stall_frames;
    }
    if (f.late_every > 0) {
        c.right.faults.late_triggers = every(f.late_every, f.late_every - 1, total);
        c.right.faults.late_delay_ns = int64_t(1.5e9 / config.rate_hz);
    }
    return c;
}

SimBoard::SimBoard(const SimBoardConfig& config) : config_(config) {}
SimBoard::~SimBoard() = default;  // the rig stops itself

Result<std::unique_ptr<SimBoard>> SimBoard::create(const SimBoardConfig& config, const Log& log) {
    std::unique_ptr<SimBoard> b(new SimBoard(config));
    auto s = core::SuitScene::create(sim_scene_config(config));
    if (!s)
        return s.error();
    b->scene_.emplace(std::move(*s));
    b->calib_ = b->scene_->calibration();
    b->fabric_ = b->scene_->fabric();
    b->scorer_ = core::Scorer(core::ScorerOptions{b->fabric_.around_squares});
    const std::string scenario = core::scenario_name(config.scenario);
    if (log)
        log("sim: rendering " + std::to_string(config.prerender_frames) + " frames of scenario '" +
            scenario + "' ahead of time");
    uint32_t last_decile = 0;
    b->source_ = std::make_unique<PrerenderedSource>(
        *b->scene_, config.prerender_frames, config.rate_hz, config.exposure_us,
        [&](uint32_t k, uint32_t n) {
            if (k * 10 / n != last_decile) {
                last_decile = k * 10 / n;
                if (log)
                    log("sim: rendered " + std::to_string(k) + "/" + std::to_string(n) + " frames");
            }
        });
    auto r = SimRig::create(sim_rig_config(config, b->scene_->config().image_size), *b->source_,
                            b->clock_);
    if (!r)
        return r.error();
    b->rig_ = std::move(*r);
    return b;
}

Status SimBoard::start() {
    return rig_->start(RunMode::live);
}

Status SimBoard::stop() {
    return rig_ ? rig_->stop() : Status{};
}

bool SimBoard::train_finished() {
    return config_.pulses > 0 && !rig_->trigger().running();
}

void SimBoard::on_published(const core::MeshFrame& mesh, uint64_t trigger_seq) {
    const auto& gt = source_->ground_truth(trigger_seq);
    if (!scoring_) {
        scoring_ = scorer_.begin(mesh, gt).ok();
    } else {
        scorer_.add(mesh, gt);
    }
    if (!scoring_)
        return;
    const auto& sc = scorer_.summary();
    BoardScore out;
    out.frames = sc.frames;
    out.state0_rmse_mm = sc.state[0].rmse_mm;
    out.coverage = sc.coverage();
    out.identity_errors = sc.identity_errors;
    std::lock_guard<std::mutex> lock(score_mu_);
    score_ = out;
}

std::optional<BoardScore> SimBoard::score() const {
    std::lock_guard<std::mutex> lock(score_mu_);
    return score_;
}

}  // namespace skincap::hal::sim
