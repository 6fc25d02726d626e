// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/capture/frame_pairing.hpp"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <string>

namespace skincap::core {
namespace {

// Fixed-capacity FIFO: every bound of the pairer is one of these, so steady state never allocates.
template <class T>
class Ring {
  public:
    explicit Ring(size_t capacity = 0) : buf_(capacity) {}
    size_t size() const { return n_; }
    bool empty() const { return n_ == 0; }
    bool full() const { return n_ == buf_.size(); }
    T& operator[](size_t i) { return buf_[(head_ + i) % buf_.size()]; }
    const T& operator[](size_t i) const { return buf_[(head_ + i) % buf_.size()]; }
    T& front() { return buf_[head_]; }
    void push_back(const T& v) {  // callers make room first
        buf_[(head_ + n_) % buf_.size()] = v;
        ++n_;
    }
    void pop_front() {
        head_ = (head_ + 1) % buf_.size();
        --n_;
    }

  private:
    std::vector<T> buf_;
    size_t head_ = 0, n_ = 0;
};

constexpr int kSides = 2;

int index_of(Side s) {
    return static_cast<int>(s);
}

}  // namespace

Status validate(const PairingConfig& c) {
    auto bad = [](const char* field, const char* why) {
        return make_error(Errc::invalid_argument,
                          std::string("PairingConfig.") + field + ": " + why);
    };
    if (c.tolerance_ns <= 0) {
        return bad("tolerance_ns", "must be > 0");
    }
    if (c.max_pending_edges < 1) {
        return bad("max_pending_edges", "must be >= 1");
    }
    if (c.settle_edges >= c.max_pending_edges) {
        return bad("settle_edges",
                   "must be < max_pending_edges, or no edge settles before eviction");
    }
    if (c.max_pending_frames < 1) {
        return bad("max_pending_frames", "must be >= 1");
    }
    if (c.max_ready_pairs < 1) {
        return bad("max_ready_pairs", "must be >= 1");
    }
    return {};
}

struct PairingEngine::Impl {
    struct Edge {
        uint64_t ordinal = 0;  // position in the accepted edge stream (settling compares these)
        uint64_t seq = 0;
        int64_t t_ns = 0;
        std::array<bool, kSides> has{}, dup{};
        std::array<FrameStamp, kSides> stamp{};
        std::array<FrameId, kSides> id{};
    };
    struct Retired {  // decided edges, remembered to tell a late frame from a stray one
        int64_t t_ns = 0;
        std::array<bool, kSides> had{};
    };
    struct Early {  // frame ahead of the newest edge (its edge may still be on its way)
        FrameStamp stamp;
        FrameId id = 0;
    };

    explicit Impl(const PairingConfig& c)
        : cfg(c),
          edges(c.max_pending_edges),
          retired(c.max_pending_edges),
          early{Ring<Early>(c.max_pending_frames), Ring<Early>(c.max_pending_frames)},
          ready(c.max_ready_pairs) {
        discarded.reserve(2 * (c.max_pending_edges + c.max_pending_frames + c.max_ready_pairs));
    }

    PairingConfig cfg;
    Ring<Edge> edges;
    Ring<Retired> retired;
    std::array<Ring<Early>, kSides> early;
    Ring<IdPair> ready;
    std::vector<FrameId> discarded;
    size_t discarded_head = 0;
    PairingCounters c;

    uint64_t next_ordinal = 0;
    bool have_edge = false;
    int64_t last_edge_ns = 0;
    std::array<bool, kSides> have_horizon{};
    std::array<uint64_t, kSides> horizon{};  // newest edge ordinal each camera has reached
    std::array<bool, kSides> seen_seq{};
    std::array<uint64_t, kSides> last_seq{};

    bool matches(int64_t frame_ns, int64_t edge_ns) const {
        return std::llabs(frame_ns - cfg.expected_latency_ns - edge_ns) <= cfg.tolerance_ns;
    }

    void discard(FrameId id) { discarded.push_back(id); }

    void attach(int side, Edge& e, const FrameStamp& stamp, FrameId id) {
        if (e.has[side]) {
            ++c.duplicates;
            e.dup[side] = true;  // the pair is dropped when decided; the first frame goes then
            discard(id);
        } else {
            e.has[side] = true;
            e.stamp[side] = stamp;
            e.id[side] = id;
        }
        if (!have_horizon[side] || e.ordinal > horizon[side]) {
            horizon[side] = e.ordinal;
            have_horizon[side] = true;
        }
    }

    void emit(const Edge& e) {
        if (ready.full()) {
            ++c.dropped_overflow;
            discard(ready.front().left_id);
            discard(ready.front().right_id);
            ready.pop_front();
        }
        ready.push_back(IdPair{e.seq, e.t_ns, e.stamp[0], e.stamp[1], e.id[0], e.id[1]});
        ++c.pairs;
    }

    void decide_front() {
        const Edge e = edges.front();
        edges.pop_front();
        if (retired.full()) {
            retired.pop_front();
        }
        retired.push_back(Retired{e.t_ns, e.has});
        if (e.dup[0] || e.dup[1]) {
            ++c.dropped_duplicate;
            for (int s = 0; s < kSides; ++s) {
                if (e.has[s]) {
                    discard(e.id[s]);
                }
            }
        } else if (e.has[0] && e.has[1]) {
            emit(e);
        } else if (e.has[0]) {
            ++c.dropped_missing_right;
            discard(e.id[0]);
        } else if (e.has[1]) {
            ++c.dropped_missing_left;
            discard(e.id[1]);
        } else {
            ++c.dropped_missing_both;
        }
    }

    // Decides edges both cameras have moved past by settle_edges edges.
    void settle() {
        while (!edges.empty() && have_horizon[0] && have_horizon[1] &&
               edges.front().ordinal + cfg.settle_edges <= std::min(horizon[0], horizon[1])) {
            decide_front();
        }
    }

    // Frames that were waiting for an edge: match the new one, give up on those it passed.
    void match_early(int side, Edge& e) {
        auto& q = early[side];
        const size_t n = q.size();
        for (size_t i = 0; i < n; ++i) {
            const Early f = q.front();
            q.pop_front();
            if (matches(f.stamp.timestamp_ns, e.t_ns)) {
                attach(side, e, f.stamp, f.id);
            } else if (f.stamp.timestamp_ns - cfg.expected_latency_ns < e.t_ns) {
                ++c.unmatched_frames;  // between the previous edge and this one: matches neither
                discard(f.id);
            } else {
                q.push_back(f);
            }
        }
    }

    void add_edge(uint64_t seq, int64_t t_ns) {
        if (have_edge && t_ns <= last_edge_ns) {
            ++c.edges_out_of_order;
            return;
        }
        have_edge = true;
        last_edge_ns = t_ns;
        ++c.edges;
        if (edges.full()) {
            ++c.evicted_edges;
            decide_front();
        }
        Edge e;
        e.ordinal = next_ordinal++;
        e.seq = seq;
        e.t_ns = t_ns;
        edges.push_back(e);
        Edge& back = edges[edges.size() - 1];
        for (int s = 0; s < kSides; ++s) {
            match_early(s, back);
        }
        settle();
    }

    void note_sequence(int side, uint64_t seq) {
        if (seen_seq[side]) {
            if (seq < last_seq[side]) {
                ++(side == 0 ? c.sequence_restarts_left : c.sequence_restarts_right);
            } else if (seq > last_seq[side] + 1) {
                (side == 0 ? c.sequence_gaps_left : c.sequence_gaps_right) +=
                    seq - last_seq[side] - 1;
            }
        }
        seen_seq[side] = true;
        last_seq[side] = seq;
    }

    void add_frame(Side s, const FrameStamp& stamp, FrameId id) {
        const int side = index_of(s);
        ++(side == 0 ? c.frames_left : c.frames_right);
        note_sequence(side, stamp.camera_seq);

        // Pending edges, oldest first: at most one should match.
        Edge* match = nullptr;
        int n_match = 0;
        for (size_t i = 0; i < edges.size(); ++i) {
            if (matches(stamp.timestamp_ns, edges[i].t_ns)) {
                match = &edges[i];
                ++n_match;
            }
        }
        if (n_match > 1) {
            ++c.ambiguous_frames;
            discard(id);
            return;
        }
        if (match != nullptr) {
            attach(side, *match, stamp, id);
            settle();
            return;
        }
        // Its edge may already be decided: a duplicate of a frame that went out, or a late one.
        for (size_t i = 0; i < retired.size(); ++i) {
            if (matches(stamp.timestamp_ns, retired[i].t_ns)) {
                ++(retired[i].had[side] ? c.duplicates : c.late);
                discard(id);
                return;
            }
        }
        // Ahead of every edge seen so far: the edge may still come (edges and frames race).
        if (!have_edge ||
            stamp.timestamp_ns - cfg.expected_latency_ns > last_edge_ns + cfg.tolerance_ns) {
            auto& q = early[side];
            if (q.full()) {
                ++c.evicted_frames;
                discard(q.front().id);
                q.pop_front();
            }
            q.push_back(Early{stamp, id});
            return;
        }
        ++c.unmatched_frames;
        discard(id);
    }

    void flush() {
        while (!edges.empty()) {
            decide_front();
        }
        for (auto& q : early) {
            while (!q.empty()) {
                ++c.unmatched_frames;
                discard(q.front().id);
                q.pop_front();
            }
        }
    }
};

Result<PairingEngine> PairingEngine::create(const PairingConfig& config) {
    if (auto st = validate(config); !st) {
        return st.error();
    }
    return PairingEngine(std::make_unique<Impl>(config));
}

PairingEngine::PairingEngine(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PairingEngine::PairingEngine(PairingEngine&&) noexcept = default;
PairingEngine& PairingEngine::operator=(PairingEngine&&) noexcept = default;
PairingEngine::~PairingEngine() = default;

void PairingEngine::add_edge(uint64_t trigger_seq, int64_t trigger_ns) {
    impl_->add_edge(trigger_seq, trigger_ns);
}

void PairingEngine::add_frame(Side side, const FrameStamp& stamp, FrameId id) {
    impl_->add_frame(side, stamp, id);
}

void PairingEngine::flush() {
    impl_->flush();
}

bool PairingEngine::pop_pair(IdPair& out) {
    if (impl_->ready.empty()) {
        return false;
    }
    out = impl_->ready.front();
    impl_->ready.pop_front();
    return true;
}

bool PairingEngine::pop_discarded(FrameId& out) {
    auto& d = impl_->discarded;
    if (impl_->discarded_head == d.size()) {
        d.clear();  // keeps the capacity
        impl_->discarded_head = 0;
        return false;
    }
    out = d[impl_->discarded_head++];
    return true;
}

size_t PairingEngine::ready_pairs() const {
    return impl_->ready.size();
}
size_t PairingEngine::pending_edges() const {
    return impl_->edges.size();
}
const PairingCounters& PairingEngine::counters() const {
    return impl_->c;
}
const PairingConfig& PairingEngine::config() const {
    return impl_->cfg;
}

}  // namespace skincap::core
