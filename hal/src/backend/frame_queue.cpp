// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/backend/frame_queue.hpp"

#include <chrono>

namespace skincap::hal {

FrameQueue::FrameQueue(size_t capacity) : ring_(capacity < 1 ? 1 : capacity) {}

void FrameQueue::reset(size_t capacity) {
    std::vector<Frame> old;
    {
        std::lock_guard lock(mu_);
        old.swap(ring_);
        ring_ = std::vector<Frame>(capacity < 1 ? 1 : capacity);
        head_ = n_ = 0;
    }
    // `old` releases its frames here, outside the lock (release takes the pool's lock).
}

void FrameQueue::set_open(bool open) {
    std::vector<Frame> dropped;
    {
        std::lock_guard lock(mu_);
        open_ = open;
        if (!open) {
            dropped.reserve(n_);
            for (; n_ > 0; --n_, head_ = (head_ + 1) % ring_.size()) {
                dropped.push_back(std::move(ring_[head_]));
            }
            head_ = 0;
        }
    }
    cv_.notify_all();
}

bool FrameQueue::push(Frame frame) {
    {
        std::lock_guard lock(mu_);
        if (!open_ || n_ == ring_.size()) {
            return false;
        }
        ring_[(head_ + n_) % ring_.size()] = std::move(frame);
        ++n_;
    }
    cv_.notify_one();
    return true;
}

Result<Frame> FrameQueue::pop(int64_t timeout_ns) {
    std::unique_lock lock(mu_);
    if (timeout_ns > 0) {  // a poll (0) must not cost a futex call
        cv_.wait_for(lock, std::chrono::nanoseconds(timeout_ns), [&] { return n_ > 0 || !open_; });
    }
    if (n_ > 0) {
        Frame f = std::move(ring_[head_]);
        head_ = (head_ + 1) % ring_.size();
        --n_;
        return f;
    }
    if (!open_) {
        return make_error(Errc::unavailable, "camera stopped");
    }
    return make_error(Errc::timeout, "no frame within the timeout");
}

size_t FrameQueue::size() const {
    std::lock_guard lock(mu_);
    return n_;
}

}  // namespace skincap::hal
