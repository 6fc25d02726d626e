// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/health.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <vector>

namespace skincap::firmware {
namespace {

double ms(int64_t ns) {
    return double(ns) / 1e6;
}

// The summary's order (scripts/demo.sh and the tests read it); line_rank orders the health line.
// clang-format off
const HealthField kFields[] = {
    {"triggers", [](const Health& h) -> HealthValue { return h.capture.triggers; }, 1, "triggers ", "", true},
    {"trigger_missed", [](const Health& h) -> HealthValue { return h.capture.trigger_missed; }, 2, " (missed ", ")", true},
    {"frames_left", [](const Health& h) -> HealthValue { return h.capture.frames_left; }, 3, ", frames ", "", true},
    {"frames_right", [](const Health& h) -> HealthValue { return h.capture.frames_right; }, 4, "/", "", true},
    {"camera_drops", [](const Health& h) -> HealthValue { return h.capture.camera_drops; }, 5, ", camera drops ", "", true},
    {"camera_restarts", [](const Health& h) -> HealthValue { return h.capture.camera_restarts; }, 6, ", restarts ", "", true},
    {"paired", [](const Health& h) -> HealthValue { return h.capture.paired; }, 7, ", paired ", "", true},
    {"unpaired", [](const Health& h) -> HealthValue { return h.capture.unpaired; }, 8, ", unpaired ", "", true},
    {"core_drops", [](const Health& h) -> HealthValue { return h.capture.pairs_dropped; }, 9, ", core drops ", "", true},
    {"untracked", [](const Health& h) -> HealthValue { return h.core.untracked; }, 10, ", untracked ", "", true},
    {"tracked", [](const Health& h) -> HealthValue { return h.core.tracked; }, 11, ", tracked ", "", true},
    {"track_errors", [](const Health& h) -> HealthValue { return h.core.track_errors; }, 0, "", "", true},
    {"published", [](const Health& h) -> HealthValue { return h.stream.published; }, 14, ", published ", "", true},
    {"publish_failures", [](const Health& h) -> HealthValue { return h.stream.publish_failures; }, 15, ", send failures ", "", true},
    {"unstreamed", [](const Health& h) -> HealthValue { return h.stream.unstreamed; }, 0, "", "", false},
    {"recorded", [](const Health& h) -> HealthValue { return h.record.recorded; }, 16, ", recorded ", "", true},
    {"record_dropped", [](const Health& h) -> HealthValue { return h.record.record_dropped; }, 17, " (dropped ", ")", true},
    {"record_errors", [](const Health& h) -> HealthValue { return h.record.record_errors; }, 0, "", "", true},
    {"latency_p50_ms", [](const Health& h) -> HealthValue { return ms(h.core.latency_p50_ns); }, 18, ", latency p50 ", " ms", true},
    {"latency_p99_ms", [](const Health& h) -> HealthValue { return ms(h.core.latency_p99_ns); }, 19, " p99 ", " ms", true},
    {"latency_max_ms", [](const Health& h) -> HealthValue { return ms(h.core.latency_max_ns); }, 20, " max ", " ms", true},
    {"latency_mean_ms", [](const Health& h) -> HealthValue { return ms(h.core.latency_mean_ns); }, 0, "", "", false},
    {"trigger_to_capture_ms", [](const Health& h) -> HealthValue { return ms(h.core.trigger_to_capture_ns); }, 0, "", "", false},
    {"track_ms_mean", [](const Health& h) -> HealthValue { return h.core.track_ms_mean; }, 13, ", ", " ms)", true},
    {"rest_from_state", [](const Health& h) -> HealthValue { return h.rest.from_state; }, 0, "", "", false},
    {"tracking_from_state", [](const Health& h) -> HealthValue { return h.rest.tracking_from_state; }, 0, "", "", false},
    {"state_saves", [](const Health& h) -> HealthValue { return h.rest.state_saves; }, 0, "", "", false},
    {"rest_vertices", [](const Health& h) -> HealthValue { return uint64_t(h.rest.vertices); }, 0, "", "", false},
    {"rest_attempts", [](const Health& h) -> HealthValue { return h.rest.attempts; }, 0, "", "", false},
    {"rest_failures", [](const Health& h) -> HealthValue { return h.rest.failures; }, 0, "", "", false},
    {"vertices", [](const Health& h) -> HealthValue { return uint64_t(h.core.vertices); }, 12, " (", " vertices", true},
    {"measured", [](const Health& h) -> HealthValue { return uint64_t(h.core.measured); }, 0, "", "", true},
    {"tracking_lost", [](const Health& h) -> HealthValue { return h.core.lost; }, 0, "", "", true},
    {"lost_episodes", [](const Health& h) -> HealthValue { return h.core.lost_episodes; }, 0, "", "", true},
    {"scored_frames", [](const Health& h) -> HealthValue { return h.score.frames; }, 0, "", "", false},
    {"state0_rmse_mm", [](const Health& h) -> HealthValue { return h.score.state0_rmse_mm; }, 0, "", "", false},
    {"coverage", [](const Health& h) -> HealthValue { return h.score.coverage; }, 0, "", "", false},
    {"identity_errors", [](const Health& h) -> HealthValue { return h.score.identity_errors; }, 0, "", "", false},
};
// clang-format on

// The line's fields in their rank order, sorted once.
std::vector<const HealthField*> line_fields() {
    std::vector<const HealthField*> out;
    for (const auto& f : kFields)
        if (f.line_rank > 0)
            out.push_back(&f);
    std::sort(out.begin(), out.end(), [](const HealthField* a, const HealthField* b) {
        return a->line_rank < b->line_rank;
    });
    return out;
}

}  // namespace

const char* mode_name(Mode m) {
    switch (m) {
        case Mode::starting:
            return "starting";
        case Mode::idle:
            return "idle";
        case Mode::waiting_rest:
            return "waiting for rest pose";
        case Mode::tracking:
            return "tracking";
        case Mode::recording:
            return "recording";
        case Mode::stopped:
            return "stopped";
    }
    return "?";
}

std::span<const HealthField> health_fields() {
    return kFields;
}

std::string health_line(const Health& h) {
    static const std::vector<const HealthField*> fields = line_fields();
    std::string out = h.state + (h.take.empty() ? "" : " ") + h.take + ": ";
    for (const HealthField* f : fields) {
        char value[64];
        const HealthValue v = f->get(h);
        if (const auto* d = std::get_if<double>(&v))
            std::snprintf(value, sizeof value, "%.2f", *d);
        else if (const auto* u = std::get_if<uint64_t>(&v))
            std::snprintf(value, sizeof value, "%llu", (unsigned long long)*u);
        else
            std::snprintf(value, sizeof value, "%s", std::get<bool>(v) ? "true" : "false");
        out += f->line_before;
        out += value;
        out += f->line_after;
    }
    return out;
}

}  // namespace skincap::firmware
