// SPDX-License-Identifier: Apache-2.0
// The take recorder: which take runs (its name, whether it records and/or streams), and the raw
// pairs of a recording take copied by the core's thread into a drop-oldest queue and written by
// the recorder's own thread (idle priority: encoding is the heaviest, least urgent work) to
// record_dir/NAME with core::TakeWriter.
// Locks, in this order when nested: writer_mu_ (the writer; the recorder writes under it,
// stop_take finishes it) -> mu_ (the take and the counters). drain_mu_ stands alone.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <opencv2/core.hpp>

#include "skincap/core/io/take.hpp"
#include "skincap/firmware/bounded_queue.hpp"
#include "skincap/firmware/config.hpp"
#include "skincap/firmware/health.hpp"
#include "skincap/hal/paired_capture.hpp"

namespace skincap::firmware {

struct TakeState {
    std::string name;  // "": none running
    bool record = false, stream = false;
};

class TakeRecorder {
  public:
    // Borrows all three: they must outlive this.
    TakeRecorder(const DaemonConfig& config, const core::StereoCalibration& calib,
                 const core::FabricInfo& fabric);
    ~TakeRecorder();

    Status open();  // creates record_dir (if configured)
    void start();   // the recorder's thread (with record_dir only)
    void join();    // after close(): once it has written what it holds

    // A request's own checks (the name, record or stream), before any state is looked at.
    static Status check(const std::string& name, bool record, bool stream);
    // Operations (one at a time: the pipeline's ops lock). See Pipeline::start_take, stop_take.
    Status start_take(const std::string& name, bool record, bool stream);
    Status stop_take();
    // At stop, after join(): the take is whole.
    Status finish();

    // Core thread: a copy of the pair for the recorder while a take records.
    void offer(const hal::StereoFrame& p);
    void close();  // core thread, at its end: no more pairs

    bool streaming() const { return streaming_; }  // meshes are streamed (between takes too)
    TakeState take() const;
    RecordHealth health() const;

  private:
    // The pair's images copied (the camera's buffers go back at once), and the take it belongs
    // to (pairs still queued when a take ends are not written into the next).
    struct Item {
        uint64_t take_gen = 0;
        core::PairMeta meta;
        cv::Mat left, right;
    };
    void run();
    void idle();

    const DaemonConfig& cfg_;
    const core::StereoCalibration& calib_;
    const core::FabricInfo& fabric_;
    BoundedQueue<Item> items_;
    std::thread thread_;
    std::atomic<bool> recording_{false}, streaming_{true}, busy_{false};
    std::atomic<uint64_t> gen_{0};
    std::mutex writer_mu_;
    std::unique_ptr<core::TakeWriter> writer_;
    mutable std::mutex mu_;
    TakeState take_;
    RecordHealth h_;
    std::mutex drain_mu_;  // the recorder's progress, waited on by stop_take
    std::condition_variable drain_cv_;
};

}  // namespace skincap::firmware
