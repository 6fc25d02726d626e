// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/paired_capture.hpp"

#include <algorithm>

namespace skincap::hal {

core::PairingConfig live_pairing_config(double rate_hz, PairingMode mode) {
    core::PairingConfig p;
    p.expected_latency_ns = kTriggerToTimestampNs;
    // Wide enough for trigger and timestamp jitter, well below half a period.
    p.tolerance_ns = std::min<int64_t>(2'000'000, static_cast<int64_t>(0.2e9 / rate_hz));
    p.max_ready_pairs = 8;
    if (mode == PairingMode::immediate) {
        p.settle_edges = 0;
        p.max_pending_edges = 4;  // 67 ms at 60 Hz, far more than a frame's delivery takes
        p.max_pending_frames = 3;
    } else {
        p.settle_edges = 1;
        p.max_pending_edges = 16;
        p.max_pending_frames = 8;
    }
    return p;
}

Result<std::unique_ptr<PairedCapture>> PairedCapture::create(StereoRig& rig, Trigger& trigger,
                                                             const core::PairingConfig& config) {
    auto pairer = core::FramePairer<Frame>::create(config);
    if (!pairer) {
        return pairer.error();
    }
    return std::unique_ptr<PairedCapture>(new PairedCapture(rig, trigger, std::move(*pairer)));
}

Status PairedCapture::take_edge(Result<TriggerEdge> e, bool& got) {
    got = e.ok();
    if (e) {
        pairer_.add_edge(e->sequence, e->timestamp_ns);
        return {};
    }
    const Errc c = e.error().code;
    if (c == Errc::timeout || c == Errc::unavailable || c == Errc::not_found) {
        return {};
    }
    return e.error();
}

Status PairedCapture::poll(int64_t timeout_ns) {
    // Block on the trigger: its edge comes before the frames it causes.
    bool got = false;
    if (auto st = take_edge(trigger_.wait_edge(timeout_ns), got); !st) {
        return st;
    }
    while (got) {
        if (auto st = take_edge(trigger_.wait_edge(0), got); !st) {
            return st;
        }
    }
    for (int v = 0; v < 2; ++v) {
        Camera& cam = rig_.camera(v);
        const auto side = v == 0 ? core::Side::left : core::Side::right;
        for (auto f = cam.wait_frame(0); f.ok(); f = cam.wait_frame(0)) {
            const auto seq = f->sequence();
            const auto ts = f->timestamp_ns();
            pairer_.add_frame(side, seq, ts, std::move(*f));
        }
    }
    return {};
}

}  // namespace skincap::hal
