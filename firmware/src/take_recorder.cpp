// SPDX-License-Identifier: Apache-2.0
#include "take_recorder.hpp"

#include <chrono>

#include <spdlog/spdlog.h>

#include "skincap/firmware/take_name.hpp"
#include "state_store.hpp"

namespace skincap::firmware {

namespace fs = std::filesystem;

TakeRecorder::TakeRecorder(const DaemonConfig& config, const core::StereoCalibration& calib,
                           const core::FabricInfo& fabric)
    : cfg_(config), calib_(calib), fabric_(fabric), items_(config.queues.record) {}

TakeRecorder::~TakeRecorder() {
    items_.close();
    join();
}

Status TakeRecorder::open() {
    if (cfg_.record_dir.empty())
        return {};
    std::error_code ec;
    fs::create_directories(cfg_.record_dir, ec);
    if (ec)
        return make_error(Errc::io_error, "record_dir " + cfg_.record_dir.string() +
                                              ": cannot create: " + ec.message());
    return {};
}

void TakeRecorder::start() {
    if (!cfg_.record_dir.empty())
        thread_ = std::thread([this] { run(); });
}

void TakeRecorder::join() {
    if (thread_.joinable())
        thread_.join();
}

Status TakeRecorder::check(const std::string& name, bool record, bool stream) {
    if (!valid_take_name(name))
        return make_error(
            Errc::invalid_argument,
            "take name '" + name + "': 1 to 64 of A-Z a-z 0-9 . _ -, not starting with . _ or -");
    if (!record && !stream)
        return make_error(Errc::invalid_argument, "a take records, streams or both");
    return {};
}

Status TakeRecorder::start_take(const std::string& name, bool record, bool stream) {
    {
        std::lock_guard<std::mutex> lock(mu_);
        if (take_.name == name && take_.record == record && take_.stream == stream)
            return {};  // already running: idempotent
        if (!take_.name.empty())
            return make_error(Errc::unavailable,
                              "take '" + take_.name + "' is running: stop it first");
    }
    std::unique_ptr<core::TakeWriter> w;
    if (record) {
        if (cfg_.record_dir.empty())
            return make_error(Errc::unavailable,
                              "record_dir is not configured: this box cannot record takes");
        const fs::path dir = cfg_.record_dir / name;
        std::error_code ec;
        if (fs::exists(dir, ec) || fs::exists(dir.string() + ".partial", ec))
            return make_error(Errc::unavailable,
                              "take '" + name + "' exists on the box (" + dir.string() + ")");
        core::TakeWriterOptions wo;
        wo.format = cfg_.record_format == RecordFormat::pgm ? core::ImageFormat::pgm
                                                            : core::ImageFormat::png;
        auto made = core::TakeWriter::create(dir, calib_, fabric_, wo);
        if (!made)
            return make_error(made.error().code, "take '" + name + "': " + made.error().message);
        w = std::move(*made);
        spdlog::info("take '{}': recording the raw pairs to {}", name, dir.string());
    }
    {
        std::lock_guard<std::mutex> lock(writer_mu_);
        writer_ = std::move(w);
        ++gen_;
    }
    recording_ = record;
    streaming_ = stream;
    std::lock_guard<std::mutex> lock(mu_);
    take_ = TakeState{name, record, stream};
    spdlog::info("take '{}' started ({}{})", name, record ? "record" : "",
                 stream ? (record ? ", stream" : "stream") : "");
    return {};
}

Status TakeRecorder::stop_take() {
    std::string name;
    {
        std::lock_guard<std::mutex> lock(mu_);
        if (take_.name.empty())
            return {};  // none running: idempotent
        name = take_.name;
    }
    recording_ = false;
    // What is queued for the recorder belongs to the take: let it be written (bounded).
    if (thread_.joinable()) {
        std::unique_lock<std::mutex> lock(drain_mu_);
        drain_cv_.wait_for(lock, std::chrono::seconds(30),
                           [&] { return items_.size() == 0 && !busy_; });
    }
    Status result;
    uint64_t frames = 0;
    {
        std::lock_guard<std::mutex> lock(writer_mu_);
        ++gen_;  // anything still queued is not this take's
        if (writer_) {
            frames = writer_->frames_written();
            result = writer_->finish();
            writer_.reset();
        }
    }
    streaming_ = true;  // between takes the box streams
    std::lock_guard<std::mutex> lock(mu_);
    take_ = TakeState{};
    if (!result)
        return make_error(result.error().code,
                          "take '" + name + "' not finished: " + result.error().message);
    spdlog::info("take '{}' stopped ({} pairs recorded)", name, frames);
    return {};
}

Status TakeRecorder::finish() {
    std::lock_guard<std::mutex> lock(writer_mu_);
    if (!writer_)
        return {};
    auto st = writer_->finish();
    if (!st)
        spdlog::error("recorder: {}", st.error().message);
    writer_.reset();
    return st;
}

void TakeRecorder::offer(const hal::StereoFrame& p) {
    if (!recording_)
        return;
    Item r;
    r.take_gen = gen_;
    r.meta.trigger_seq = p.trigger_seq;
    r.meta.trigger_ns = p.trigger_ns;
    r.meta.left_ts_ns = p.left.timestamp_ns();
    r.meta.right_ts_ns = p.right.timestamp_ns();
    r.meta.left_seq = p.left.sequence();
    r.meta.right_seq = p.right.sequence();
    r.meta.exposure_us = p.left.exposure_us();
    r.left = p.left.image().clone();
    r.right = p.right.image().clone();
    const bool dropped = items_.push(std::move(r));
    std::lock_guard<std::mutex> lock(mu_);
    h_.record_dropped += dropped;
}

void TakeRecorder::close() {
    items_.close();
}

TakeState TakeRecorder::take() const {
    std::lock_guard<std::mutex> lock(mu_);
    return take_;
}

RecordHealth TakeRecorder::health() const {
    std::lock_guard<std::mutex> lock(mu_);
    return h_;
}

void TakeRecorder::idle() {
    {
        std::lock_guard<std::mutex> lock(drain_mu_);
        busy_ = false;
    }
    drain_cv_.notify_all();
}

void TakeRecorder::run() {
    lower_priority("recorder");
    for (;;) {
        auto r = items_.pop(std::chrono::milliseconds(100));
        if (!r) {
            if (items_.closed_and_empty())
                break;
            continue;
        }
        busy_ = true;
        std::lock_guard<std::mutex> wlock(writer_mu_);
        if (!writer_ || r->take_gen != gen_) {
            // Queued before its take ended.
            idle();
            std::lock_guard<std::mutex> lock(mu_);
            ++h_.record_dropped;
            continue;
        }
        // Pairs the queue dropped leave no gap in the take's numbering; their trigger_seq does.
        r->meta.index = writer_->frames_written();
        auto st = writer_->write_frame(r->meta, r->left, r->right);
        idle();
        {
            std::lock_guard<std::mutex> lock(mu_);
            h_.recorded += bool(st);
            h_.record_errors += !st;
        }
        if (!st)
            spdlog::error("recorder: {}", st.error().message);
    }
}

}  // namespace skincap::firmware
