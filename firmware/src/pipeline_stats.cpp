// SPDX-License-Identifier: Apache-2.0
#include "pipeline_stats.hpp"

#include <algorithm>

namespace skincap::firmware {
namespace {

double mean(const std::vector<int64_t>& v) {
    double sum = 0;
    for (int64_t x : v)
        sum += double(x);
    return v.empty() ? 0 : sum / double(v.size());
}

int64_t pct(std::vector<int64_t> v, double p) {
    if (v.empty())
        return 0;
    const size_t k = std::min(v.size() - 1, size_t(p / 100.0 * double(v.size())));
    std::nth_element(v.begin(), v.begin() + long(k), v.end());
    return v[k];
}

uint64_t unpaired_of(const core::PairingCounters& pc) {
    return pc.dropped_missing_left + pc.dropped_missing_right + pc.dropped_missing_both +
           pc.unmatched_frames + pc.late;
}

}  // namespace

void PipelineStats::paired(bool dropped) {
    std::lock_guard<std::mutex> lock(mu_);
    ++capture_.paired;
    capture_.pairs_dropped += dropped;
}

void PipelineStats::set_pairing(const core::PairingCounters& c) {
    std::lock_guard<std::mutex> lock(mu_);
    pairing_ = c;
}

void PipelineStats::untracked() {
    std::lock_guard<std::mutex> lock(mu_);
    ++core_.untracked;
}

void PipelineStats::track_error() {
    std::lock_guard<std::mutex> lock(mu_);
    ++core_.track_errors;
}

void PipelineStats::tracked(const Tracked& t) {
    std::lock_guard<std::mutex> lock(mu_);
    ++core_.tracked;
    capture_after_trigger_sum_ns_ += double(t.capture_after_trigger_ns);
    stream_.published += t.sent;
    stream_.publish_failures += t.streamed && !t.sent;
    stream_.unstreamed += !t.streamed;
    core_.vertices = t.vertices;
    core_.measured = t.measured;
    // 4 x measured < vertices: under a quarter measured.
    low_run_ = uint64_t(t.measured) * 4 < t.vertices ? low_run_ + 1 : 0;
    const bool lost = low_run_ >= CoreHealth::kLostFrames;
    core_.lost_episodes += lost && !core_.lost;
    core_.lost = lost;
    core_.latency_max_ns = std::max(core_.latency_max_ns, t.latency_ns);
    if (latency_ns_.size() < kWindow) {
        latency_ns_.push_back(t.latency_ns);
        step_ns_.push_back(t.step_ns);
    } else {
        latency_ns_[sample_next_] = t.latency_ns;
        step_ns_[sample_next_] = t.step_ns;
        sample_next_ = (sample_next_ + 1) % kWindow;
    }
}

void PipelineStats::drops(uint64_t& pairs_dropped, uint64_t& unpaired) const {
    std::lock_guard<std::mutex> lock(mu_);
    pairs_dropped = capture_.pairs_dropped;
    unpaired = unpaired_of(pairing_);
}

void PipelineStats::set_destination(const std::string& destination) {
    std::lock_guard<std::mutex> lock(mu_);
    stream_.destination = destination;
}

void PipelineStats::fill(Health& h) const {
    std::vector<int64_t> lat, step;
    {
        std::lock_guard<std::mutex> lock(mu_);
        h.capture.paired = capture_.paired;
        h.capture.pairs_dropped = capture_.pairs_dropped;
        h.capture.unpaired = unpaired_of(pairing_);
        h.core = core_;
        h.stream.published = stream_.published;
        h.stream.publish_failures = stream_.publish_failures;
        h.stream.unstreamed = stream_.unstreamed;
        h.stream.destination = stream_.destination;
        h.core.trigger_to_capture_ns =
            core_.tracked ? int64_t(capture_after_trigger_sum_ns_ / double(core_.tracked)) : 0;
        lat = latency_ns_;
        step = step_ns_;
    }
    h.core.latency_p50_ns = pct(lat, 50);
    h.core.latency_p99_ns = pct(lat, 99);
    h.core.track_ms_mean = mean(step) / 1e6;
    h.core.latency_mean_ns = int64_t(mean(lat));
}

}  // namespace skincap::firmware
