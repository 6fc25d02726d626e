// SPDX-License-Identifier: Apache-2.0
// The trigger line shared by both cameras. A master drives a pulse train (rate, width = exposure);
// a slave/monitor reports timestamped rising edges of the line, which the frame pairer matches
// frames against. Each ability is optional: a backend without it answers Errc::not_supported
// (the gpiod backend monitors a line; a replay trigger only reports recorded edges).
#pragma once

#include <cstdint>
#include <string>

#include "skincap/core/base/result.hpp"

namespace skincap::hal {

struct TriggerEdge {
    uint64_t sequence = 0;     // edges reported since start, from 0; a gap is a lost edge
    int64_t timestamp_ns = 0;  // rising edge [ns, the trigger's Clock]
};

struct PulseTrain {
    double rate_hz = 60.0;
    uint32_t pulse_width_us = 4000;  // cameras in external mode expose this long: the high time
                                     // on the sim line; on the IMX296's XTR (gpiod) the low time
                                     // is 14.26 us shorter
    uint64_t count = 0;              // pulses to emit, 0 = until stop_pulses()
};

struct TriggerCounters {
    uint64_t pulses = 0;        // pulses driven on the line (master)
    uint64_t edges = 0;         // edges queued for wait_edge()
    uint64_t lost_edges = 0;    // edges the monitor missed or dropped (queue full)
    uint64_t missed_slots = 0;  // pulse slots not driven (master too late, injected fault)
};

class Trigger {
  public:
    virtual ~Trigger() = default;

    virtual const std::string& id() const = 0;

    // Master: drive pulses until count is reached or stop_pulses().
    virtual Status start_pulses(const PulseTrain& /*train*/) {
        return make_error(Errc::not_supported, id() + ": cannot drive the trigger line");
    }
    virtual Status stop_pulses() {
        return make_error(Errc::not_supported, id() + ": cannot drive the trigger line");
    }

    // Monitor: the oldest edge not yet taken, waiting up to timeout_ns of real time (0: poll).
    // Errc::timeout when none came, not_found at the end of a finite source.
    virtual Result<TriggerEdge> wait_edge(int64_t /*timeout_ns*/) {
        return make_error(Errc::not_supported, id() + ": cannot timestamp trigger edges");
    }

    virtual TriggerCounters counters() const = 0;
};

}  // namespace skincap::hal
