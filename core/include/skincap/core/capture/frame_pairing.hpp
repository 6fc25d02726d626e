// SPDX-License-Identifier: Apache-2.0
// Pairs left and right camera frames by trigger edge. Pure logic: no threads, no clocks; the caller
// feeds trigger edges and frames in whatever order they arrive and takes pairs out.
//
// Each frame is assigned to the trigger edge whose time it matches within a tolerance:
//   |frame timestamp - edge time - expected latency| <= tolerance.
// Matching is by time, not by camera sequence number, so a camera that drops, stalls or restarts
// its numbering never shifts the pairing of later frames. An edge is decided once both cameras have
// moved past it (see PairingConfig::settle_edges), when too many edges are pending, or on flush():
// a missing, duplicated or late frame drops that edge's pair and is counted, never fatal.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

enum class Side : uint8_t { left = 0, right = 1 };

struct PairingConfig {
    // A frame belongs to an edge when |timestamp - edge - expected_latency_ns| <= tolerance_ns.
    // Keep it below half the trigger period, or a frame may match two edges (counted as ambiguous).
    int64_t tolerance_ns = 2'000'000;
    int64_t expected_latency_ns = 0;  // trigger edge -> sensor timestamp [ns]
    // An edge is decided once each camera has delivered a frame for an edge at least this many
    // edges later. 0: a complete pair is produced at once (a duplicate arriving afterwards is only
    // counted); 1: one frame of latency, during which a duplicate still drops the pair; n > 1 also
    // tolerates a camera delivering its frames up to n - 1 edges out of order.
    uint32_t settle_edges = 1;
    size_t max_pending_edges = 32;   // undecided edges; when full, the oldest is decided (evicted)
    size_t max_pending_frames = 16;  // per camera: frames ahead of the newest edge, awaiting it
    size_t max_ready_pairs = 16;  // produced pairs not yet taken; when full, the oldest is dropped
};

// invalid_argument naming the field when the config cannot work.
Status validate(const PairingConfig& config);

// Runtime faults are counted (PX4 style). After flush(), every accepted edge is in exactly one of
// pairs, dropped_missing_left/right/both, dropped_duplicate.
struct PairingCounters {
    uint64_t edges = 0;                          // trigger edges accepted
    uint64_t edges_out_of_order = 0;             // edges not later than the previous one: ignored
    uint64_t frames_left = 0, frames_right = 0;  // frames offered
    uint64_t pairs = 0;                          // pairs produced
    uint64_t dropped_missing_left = 0;           // edge decided without a left frame
    uint64_t dropped_missing_right = 0;
    uint64_t dropped_missing_both = 0;
    uint64_t dropped_duplicate = 0;  // edge dropped because a camera gave it two frames
    uint64_t dropped_overflow = 0;   // produced pairs nobody took before max_ready_pairs (in pairs)
    uint64_t duplicates = 0;         // frames for an edge that already had that camera's frame
    uint64_t late = 0;               // frames whose edge was already decided without them
    uint64_t unmatched_frames = 0;   // frames matching no edge within tolerance
    uint64_t ambiguous_frames = 0;   // frames matching two edges (tolerance too wide)
    uint64_t evicted_edges = 0;      // edges decided early because max_pending_edges was reached
    uint64_t evicted_frames = 0;     // frames dropped waiting for an edge (max_pending_frames)
    uint64_t sequence_restarts_left = 0, sequence_restarts_right = 0;  // camera seq went backwards
    uint64_t sequence_gaps_left = 0, sequence_gaps_right = 0;  // camera seqs skipped (camera drops)
};

struct FrameStamp {
    uint64_t camera_seq = 0;
    int64_t timestamp_ns = 0;  // sensor timestamp [ns, same clock as the edges]
};

// The untyped engine: frames are named by small ids chosen by the caller. Discarded frames are
// reported by id (pop_discarded) so the caller can release what they hold. Memory is allocated at
// create(); after that only the discard list may grow if the caller never drains it.
class PairingEngine {
  public:
    using FrameId = uint32_t;
    struct IdPair {
        uint64_t trigger_seq = 0;
        int64_t trigger_ns = 0;
        FrameStamp left, right;
        FrameId left_id = 0, right_id = 0;
    };

    static Result<PairingEngine> create(const PairingConfig& config);
    PairingEngine(PairingEngine&&) noexcept;
    PairingEngine& operator=(PairingEngine&&) noexcept;
    ~PairingEngine();

    void add_edge(uint64_t trigger_seq, int64_t trigger_ns);
    void add_frame(Side side, const FrameStamp& stamp, FrameId id);
    // Decides every pending edge and drops frames still waiting for an edge (end of stream). The
    // pairer stays usable: later edges must still be later than the last one.
    void flush();

    bool pop_pair(IdPair& out);
    bool pop_discarded(FrameId& out);
    size_t ready_pairs() const;
    size_t pending_edges() const;
    const PairingCounters& counters() const;
    const PairingConfig& config() const;

  private:
    struct Impl;
    explicit PairingEngine(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

template <class Payload>
struct FramePair {
    uint64_t trigger_seq = 0;
    int64_t trigger_ns = 0;
    FrameStamp left_stamp, right_stamp;
    Payload left, right;
};

// The typed pairer: holds each frame's payload (e.g. a hal::Frame, which returns its buffer to the
// camera when destroyed) and destroys it as soon as the frame is discarded.
template <class Payload>
class FramePairer {
  public:
    static Result<FramePairer> create(const PairingConfig& config) {
        auto engine = PairingEngine::create(config);
        if (!engine) {
            return engine.error();
        }
        return FramePairer(std::move(*engine));
    }

    void add_edge(uint64_t trigger_seq, int64_t trigger_ns) {
        engine_.add_edge(trigger_seq, trigger_ns);
        collect();
    }
    void add_frame(Side side, uint64_t camera_seq, int64_t timestamp_ns, Payload payload) {
        const auto id = store(std::move(payload));
        engine_.add_frame(side, FrameStamp{camera_seq, timestamp_ns}, id);
        collect();
    }
    void flush() {
        engine_.flush();
        collect();
    }

    std::optional<FramePair<Payload>> pop_pair() {
        PairingEngine::IdPair p;
        if (!engine_.pop_pair(p)) {
            return std::nullopt;
        }
        return FramePair<Payload>{p.trigger_seq, p.trigger_ns,    p.left,
                                  p.right,       take(p.left_id), take(p.right_id)};
    }

    size_t ready_pairs() const { return engine_.ready_pairs(); }
    size_t pending_edges() const { return engine_.pending_edges(); }
    const PairingCounters& counters() const { return engine_.counters(); }

  private:
    explicit FramePairer(PairingEngine engine) : engine_(std::move(engine)) {}

    PairingEngine::FrameId store(Payload&& payload) {
        if (free_.empty()) {
            slots_.emplace_back(std::move(payload));
            return static_cast<PairingEngine::FrameId>(slots_.size() - 1);
        }
        const auto id = free_.back();
        free_.pop_back();
        slots_[id].emplace(std::move(payload));
        return id;
    }
    Payload take(PairingEngine::FrameId id) {
        Payload p = std::move(*slots_[id]);
        slots_[id].reset();
        free_.push_back(id);
        return p;
    }
    void collect() {
        PairingEngine::FrameId id = 0;
        while (engine_.pop_discarded(id)) {
            slots_[id].reset();  // releases what the payload holds (a camera buffer) right away
            free_.push_back(id);
        }
    }

    PairingEngine engine_;
    std::vector<std::optional<Payload>> slots_;  // grows to the pending bound, then reused
    std::vector<PairingEngine::FrameId> free_;
};

}  // namespace skincap::core
