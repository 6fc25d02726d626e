// SPDX-License-Identifier: Apache-2.0
#include "rest_capture.hpp"

#include <algorithm>
#include <chrono>

#include <spdlog/spdlog.h>

#include "skincap/core/track/rest_model.hpp"
#include "state_store.hpp"

namespace skincap::firmware {

const char* rest_reason(core::RestFailure kind) {
    switch (kind) {
        case core::RestFailure::registration_ambiguous:
            return "stereo registration ambiguous";
        case core::RestFailure::too_few_corners:
            return "too few corners";
        case core::RestFailure::no_fabric:
            return "no fabric seen";
        case core::RestFailure::registration_failed:
        case core::RestFailure::unknown:
            break;
    }
    return "stereo registration failed";
}

RestCapture::RestCapture(const DaemonConfig& config, hal::Clock& clock,
                         const core::StereoCalibration& calib, const core::FabricInfo& fabric,
                         StateStore& store)
    : cfg_(config), clock_(clock), calib_(calib), fabric_(fabric), store_(store) {}

Result<RestOutcome> RestCapture::request(int64_t countdown_ns) {
    std::unique_lock<std::mutex> lock(mu_);
    const int64_t now = clock_.now_ns();
    const int64_t attempt_ns = int64_t(cfg_.rest.attempt_ms) * 1'000'000;
    const uint64_t id = next_id_++;
    req_ = Request{};
    req_.active = true;
    req_.id = id;
    req_.not_before_ns = now + countdown_ns;
    req_.deadline_ns = now + countdown_ns + attempt_ns;
    spdlog::info("rest pose capture {} asked{}", id,
                 countdown_ns > 0
                     ? " (countdown " + std::to_string(countdown_ns / 1'000'000'000) + " s)"
                     : std::string());
    // The deadline is checked between pairs; one attempt on a slow machine may take a while.
    const auto limit =
        std::chrono::nanoseconds(countdown_ns + attempt_ns) + std::chrono::seconds(30);
    if (!cv_.wait_for(lock, limit, [&] { return done_id_ == id; })) {
        req_.active = false;
        return make_error(Errc::timeout, "the rest pose capture did not finish");
    }
    return done_;
}

void RestCapture::learn_at_start() {
    std::lock_guard<std::mutex> lock(mu_);
    req_ = Request{};
    req_.active = true;
}

void RestCapture::loaded(uint32_t vertices, double mu_mm, double sigma_mm,
                         bool tracking_from_state) {
    std::lock_guard<std::mutex> lock(mu_);
    h_.from_state = true;
    h_.tracking_from_state = tracking_from_state;
    h_.vertices = vertices;
    h_.mu_mm = mu_mm;
    h_.sigma_mm = sigma_mm;
}

void RestCapture::finish(uint64_t id, RestOutcome o) {
    std::lock_guard<std::mutex> lock(mu_);
    req_.active = false;
    done_id_ = id;
    ++h_.attempts;
    h_.failures += !o.ok;
    if (o.ok) {
        h_.vertices = o.vertices;
        h_.mu_mm = o.mu_mm;
        h_.sigma_mm = o.sigma_mm;
        h_.from_state = false;
        h_.tracking_from_state = false;
    }
    done_ = std::move(o);
    cv_.notify_all();
}

std::unique_ptr<core::Tracker> RestCapture::try_pair(const hal::StereoFrame& p) {
    Request req;
    {
        std::lock_guard<std::mutex> lock(mu_);
        req = req_;
    }
    if (!req.active || p.trigger_ns < req.not_before_ns)
        return nullptr;
    auto r = core::rest_model_from_images(p.left.image(), p.right.image(), calib_,
                                          fabric_.square_mm, {}, {});
    std::unique_ptr<core::Tracker> fresh;
    std::string error;
    core::RestFailure failure = core::RestFailure::unknown;
    if (r) {
        if (auto s = core::close_around(*r, fabric_.around_squares); !s)
            r = s.error();
    }
    if (r) {
        auto t = core::Tracker::create(*r, calib_, {});
        if (t)
            fresh = std::move(*t);
        else
            error = t.error().message;
    } else {
        error = r.error().message;
        failure = core::rest_failure(r.error());
    }
    const int64_t now = clock_.now_ns();
    if (!fresh) {
        bool give_up = false;
        {
            std::lock_guard<std::mutex> lock(mu_);
            ++req_.tries;
            req_.last_error = error;
            req_.last_failure = failure;
            give_up = now >= req_.deadline_ns;
        }
        if (give_up) {
            RestOutcome o;
            o.reason = rest_reason(failure);
            o.message = error;
            spdlog::warn("rest pose: {} ({})", o.reason, error);
            finish(req.id, std::move(o));
        } else if (req.id == 0 && req.tries % 60 == 0) {
            spdlog::info("waiting for the rest pose: {}", error);
        }
        return nullptr;
    }
    const auto file = store_.save_rest(*r);
    RestOutcome o;
    o.ok = true;
    o.vertices = uint32_t(r->topology->vertex_count());
    cv::Point2i lo(INT32_MAX, INT32_MAX), hi(INT32_MIN, INT32_MIN);
    for (const auto& uv : r->topology->grid_uv) {
        lo = {std::min(lo.x, uv.x), std::min(lo.y, uv.y)};
        hi = {std::max(hi.x, uv.x), std::max(hi.y, uv.y)};
    }
    o.cols = uint32_t(hi.x - lo.x + 1);
    o.rows = uint32_t(hi.y - lo.y + 1);
    o.mu_mm = r->mu_mm;
    o.sigma_mm = r->sigma_mm;
    spdlog::info(
        "rest model learned and saved to {} ({} corners, {} x {} grid, mu {:.3f} mm, "
        "sigma {:.3f} mm)",
        file.string(), o.vertices, o.cols, o.rows, o.mu_mm, o.sigma_mm);
    finish(req.id, std::move(o));
    return fresh;
}

void RestCapture::check_deadline(int64_t now_ns) {
    std::unique_lock<std::mutex> lock(mu_);
    if (!req_.active || req_.id == 0 || now_ns < req_.deadline_ns)
        return;
    RestOutcome o;
    o.reason = req_.tries ? rest_reason(req_.last_failure) : "no frames";
    o.message = req_.tries ? req_.last_error : "no pair was captured";
    const uint64_t id = req_.id;
    lock.unlock();
    finish(id, std::move(o));
}

void RestCapture::stopped() {
    std::unique_lock<std::mutex> lock(mu_);
    if (!req_.active)
        return;
    const uint64_t id = req_.id;
    lock.unlock();
    RestOutcome o;
    o.reason = "stopped";
    o.message = "the capture stopped";
    finish(id, std::move(o));
}

bool RestCapture::active() const {
    std::lock_guard<std::mutex> lock(mu_);
    return req_.active;
}

RestHealth RestCapture::health() const {
    std::lock_guard<std::mutex> lock(mu_);
    return h_;
}

}  // namespace skincap::firmware
