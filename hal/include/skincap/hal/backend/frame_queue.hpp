// SPDX-License-Identifier: Apache-2.0
// For backends: completed frames on their way to Camera::wait_frame(). push() runs on the
// completion thread and never waits; pop() blocks with a timeout on the application's thread.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <vector>

#include "skincap/core/base/result.hpp"
#include "skincap/hal/frame.hpp"

namespace skincap::hal {

class FrameQueue {
  public:
    // Capacity: the camera's buffer count is enough, as every queued frame holds a buffer.
    explicit FrameQueue(size_t capacity = 1);

    // Allocates the ring once (at configure) and empties it.
    void reset(size_t capacity);
    // Opens (start) or closes (stop) the queue; closing drops the frames still queued.
    void set_open(bool open);
    // False when closed or full; the frame is then released (its buffer back to the camera).
    bool push(Frame frame);
    // Errc::timeout after timeout_ns of real time, Errc::unavailable when closed.
    Result<Frame> pop(int64_t timeout_ns);
    size_t size() const;

  private:
    mutable std::mutex mu_;
    std::condition_variable cv_;
    std::vector<Frame> ring_;
    size_t head_ = 0, n_ = 0;
    bool open_ = false;
};

}  // namespace skincap::hal
