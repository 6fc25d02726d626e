// SPDX-License-Identifier: Apache-2.0
// skincapd's pipeline: trigger -> cameras -> pairing (capture thread) -> core (its own thread:
// rest model, tracking, publishing over UDP) -> recorder (its own thread, optional). Stages are
// joined by BoundedQueues that drop their oldest item when full, so a slow stage never stalls
// capture; every drop and fault is a counter in Health, published in the stream's metadata.
// The devices are a hal::Board handed over at create(): the same code runs on the sim board
// (PrerenderedSource on the wall clock) and on the box's.
//
// Operating it (the control channel and the panel call these from their own threads): a rest pose
// is learned on request (or from the first pair, rest.at_start: learn) and replaces the old one;
// a take records the raw pairs below record_dir and/or streams; the stream's destination can be
// changed while running. The tracker's state is saved to state_dir every
// tracking_state.save_period_ms, so a restart goes on tracking where the last run stopped.
//
// Threads and who calls what (firmware/src):
// - capture thread: PairedCapture (the board's cameras and trigger) -> the pairs queue;
//   PipelineStats (paired, pairing counters).
// - core thread: StateStore::resume at start; per pair TakeRecorder::offer, RestCapture::try_pair,
//   the tracker, the publisher, Board::on_published, StateStore::maybe_save; at its end
//   StateStore::close, TakeRecorder::close, RestCapture::stopped.
// - recorder thread (TakeRecorder) and state writer thread (StateStore): their queues only.
// - any thread (controller, main): capture_rest -> RestCapture::request (waits for the core
//   thread); start_take / stop_take -> TakeRecorder; set_stream_destination; health().
// Locks: ops (one operation at a time) is taken first, only by the operations; below it each
// component has its own lock, never held while calling another component, except the
// recorder's writer lock, held while it counts (writer -> its counters). The pipeline's own pub_mu
// guards only the next publisher.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "skincap/core/base/result.hpp"
#include "skincap/firmware/config.hpp"
#include "skincap/firmware/health.hpp"
#include "skincap/hal/board.hpp"

namespace skincap::firmware {

// The outcome of a rest pose capture (capture_rest).
struct RestOutcome {
    bool ok = false;
    // Failed: "no fabric seen", "too few corners", "stereo registration ambiguous",
    // "stereo registration failed", "no frames" (nothing captured in the attempt), "stopped".
    std::string reason;
    std::string message;                        // the core's words
    uint32_t vertices = 0, rows = 0, cols = 0;  // the lattice learned, its grid's extent
    double mu_mm = 0, sigma_mm = 0;
};

class Pipeline {
  public:
    // Runs on board (the devices: make_board builds them from the configuration). Opens
    // state_dir, record_dir and the stream; errors name what failed. started_at: when the daemon
    // started, before the board was built (the sim prerenders for seconds): a tracker snapshot's
    // age is taken then.
    static Result<std::unique_ptr<Pipeline>> create(
        const DaemonConfig& config, std::unique_ptr<hal::Board> board,
        std::filesystem::file_time_type started_at = std::filesystem::file_time_type::clock::now());
    ~Pipeline();
    Pipeline(const Pipeline&) = delete;
    Pipeline& operator=(const Pipeline&) = delete;

    Status start();  // starts the threads, then the cameras and the trigger
    // Stops the trigger and cameras, drains the queues and joins every thread. Idempotent.
    Status stop();
    // True once the capture has ended by itself (max_frames reached, or a fatal device error).
    bool finished() const;
    Health health() const;
    // A first mesh frame was published since start().
    bool tracking() const;

    // Learns a new rest pose from the first pair captured countdown_ns from now that shows the
    // fabric, trying pairs for rest.attempt_ms; blocks until then. The new model is saved and
    // tracking restarts from it. Refused (Errc::unavailable, saying why) while a take runs or
    // another capture is under way.
    Result<RestOutcome> capture_rest(int64_t countdown_ns);
    // Starts take NAME: raw pairs recorded to record_dir/NAME (record) and/or meshes streamed
    // (stream; streaming is on between takes). The same take again is accepted (idempotent);
    // another running, an existing folder, or record without record_dir are refused.
    Status start_take(const std::string& name, bool record, bool stream);
    // Ends the take once the recorder has written what it holds. No take running: accepted.
    Status stop_take();
    // Streams to ADDR:PORT from the next frame (the old socket is closed). Errors name the
    // destination.
    Status set_stream_destination(const std::string& destination);

  private:
    struct Impl;
    explicit Pipeline(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace skincap::firmware
