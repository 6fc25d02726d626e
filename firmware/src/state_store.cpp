// SPDX-License-Identifier: Apache-2.0
#include "state_store.hpp"

#include <chrono>

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include "skincap/core/io/rest_model_file.hpp"
#include "skincap/core/io/tracker_state_file.hpp"

namespace skincap::firmware {
namespace {

namespace fs = std::filesystem;
constexpr const char* kRestFile = "rest_model.yml";
constexpr const char* kTrackerFile = "tracker_state.yml";

}  // namespace

void lower_priority(const char* who) {
    // This thread takes only the CPU capture and core leave. SCHED_IDLE: any normal thread that
    // wakes preempts it at once (a niced thread still holds a core for a scheduler slice, which
    // showed in the core's latency). Per thread on Linux; nice is the fallback.
    sched_param none{};
    if (::pthread_setschedparam(::pthread_self(), SCHED_IDLE, &none) == 0)
        return;
    if (::setpriority(PRIO_PROCESS, id_t(::syscall(SYS_gettid)), 10) != 0)
        spdlog::warn("{}: could not lower its priority", who);
}

StateStore::StateStore(const DaemonConfig& config, fs::file_time_type started_at)
    : cfg_(config),
      started_at_(started_at),
      save_period_ns_(int64_t(config.tracking_state.save_period_ms) * 1'000'000) {}

StateStore::~StateStore() {
    snapshots_.close();
    join();
}

Status StateStore::open() {
    std::error_code ec;
    fs::create_directories(cfg_.state_dir, ec);
    if (ec)
        return make_error(Errc::io_error, "state_dir " + cfg_.state_dir.string() +
                                              ": cannot create: " + ec.message());
    return {};
}

void StateStore::start() {
    thread_ = std::thread([this] { run(); });
}

void StateStore::join() {
    if (thread_.joinable())
        thread_.join();
}

std::optional<StateStore::Resumed> StateStore::resume(const core::StereoCalibration& calib) const {
    const fs::path rest_file = cfg_.state_dir / kRestFile;
    if (!fs::exists(rest_file))
        return std::nullopt;
    auto rest = core::load_rest_model(rest_file);
    if (!rest) {
        spdlog::warn("{}; a new rest pose is needed", rest.error().message);
        return std::nullopt;
    }
    auto t = core::Tracker::create(*rest, calib, {});
    if (!t) {
        spdlog::warn("{}: {}; a new rest pose is needed", rest_file.string(), t.error().message);
        return std::nullopt;
    }
    Resumed out;
    out.tracker = std::move(*t);
    // A tracker resumed from the rest model starts from the rest positions as its previous
    // frame: its first frame is not the rest pose (frame 0).
    out.next_index = 1;
    const fs::path snap_file = cfg_.state_dir / kTrackerFile;
    std::error_code ec;
    const auto written = fs::last_write_time(snap_file, ec);
    if (!ec) {
        const double age_s = std::chrono::duration<double>(started_at_ - written).count();
        if (age_s > double(cfg_.tracking_state.resume_max_age_s)) {
            spdlog::info(
                "{} was {:.0f} s old at start (tracking_state.resume_max_age_s {}): tracking "
                "starts from the rest model",
                snap_file.string(), age_s, cfg_.tracking_state.resume_max_age_s);
        } else if (auto snap = core::load_tracker_snapshot(snap_file); !snap) {
            spdlog::warn("{}; tracking starts from the rest model", snap.error().message);
        } else if (auto st = out.tracker->restore(*snap); !st) {
            spdlog::warn("{}: {}; tracking starts from the rest model", snap_file.string(),
                         st.error().message);
        } else {
            out.next_index = snap->frames;
            out.from_snapshot = true;
            spdlog::info("tracking resumed from {} ({:.1f} s old at start, {} vertices, frame {})",
                         snap_file.string(), age_s, snap->vertex_count(), snap->frames);
        }
    }
    spdlog::info("rest model loaded from {} ({} corners, mu {:.3f} mm, sigma {:.3f} mm)",
                 rest_file.string(), rest->topology->vertex_count(), rest->mu_mm, rest->sigma_mm);
    out.vertices = uint32_t(rest->topology->vertex_count());
    out.mu_mm = rest->mu_mm;
    out.sigma_mm = rest->sigma_mm;
    return out;
}

fs::path StateStore::save_rest(const core::RestModel& rest) {
    const fs::path file = cfg_.state_dir / kRestFile;
    if (auto st = core::save_rest_model(file, rest); !st)
        spdlog::warn("rest model not persisted: {}", st.error().message);
    std::error_code ec;
    fs::remove(cfg_.state_dir / kTrackerFile, ec);
    return file;
}

void StateStore::maybe_save(int64_t now_ns, const core::Tracker& tracker) {
    if (save_period_ns_ > 0 && now_ns >= next_save_ns_) {
        next_save_ns_ = now_ns + save_period_ns_;
        snapshots_.push(tracker.snapshot());
    }
}

void StateStore::close(const core::Tracker* tracker) {
    if (tracker && cfg_.tracking_state.save_period_ms > 0)
        snapshots_.push(tracker->snapshot());
    snapshots_.close();
}

uint64_t StateStore::saves() const {
    std::lock_guard<std::mutex> lock(mu_);
    return saves_;
}

uint64_t StateStore::save_errors() const {
    std::lock_guard<std::mutex> lock(mu_);
    return errors_;
}

void StateStore::run() {
    lower_priority("state writer");
    const fs::path file = cfg_.state_dir / kTrackerFile;
    for (;;) {
        auto s = snapshots_.pop(std::chrono::milliseconds(200));
        if (!s) {
            if (snapshots_.closed_and_empty())
                break;
            continue;
        }
        auto st = core::save_tracker_snapshot(file, *s);
        {
            std::lock_guard<std::mutex> lock(mu_);
            saves_ += bool(st);
            errors_ += !st;
        }
        if (!st)
            spdlog::warn("tracking state not saved: {}", st.error().message);
    }
}

}  // namespace skincap::firmware
