// SPDX-License-Identifier: Apache-2.0
// A bounded queue between two of skincapd's threads that never blocks its producer: when full,
// push() drops the oldest item (counted by the caller), so a slow stage costs old frames, never
// the capture of new ones.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>

namespace skincap::firmware {

template <typename T>
class BoundedQueue {
  public:
    explicit BoundedQueue(size_t capacity) : capacity_(capacity < 1 ? 1 : capacity) {}

    // True if the oldest item was dropped to make room. After close(), items are refused (and
    // reported as dropped).
    bool push(T item) {
        bool dropped = false;
        {
            std::lock_guard<std::mutex> lock(mu_);
            if (closed_)
                return true;
            if (items_.size() >= capacity_) {
                items_.pop_front();
                dropped = true;
            }
            items_.push_back(std::move(item));
        }
        cv_.notify_one();
        return dropped;
    }

    // The oldest item, waiting up to timeout; empty on timeout or once closed and drained.
    std::optional<T> pop(std::chrono::milliseconds timeout) {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait_for(lock, timeout, [&] { return !items_.empty() || closed_; });
        if (items_.empty())
            return std::nullopt;
        T item = std::move(items_.front());
        items_.pop_front();
        return item;
    }

    // No more pushes; pop() drains what is left, then returns empty at once.
    void close() {
        {
            std::lock_guard<std::mutex> lock(mu_);
            closed_ = true;
        }
        cv_.notify_all();
    }
    bool closed_and_empty() const {
        std::lock_guard<std::mutex> lock(mu_);
        return closed_ && items_.empty();
    }
    size_t size() const {
        std::lock_guard<std::mutex> lock(mu_);
        return items_.size();
    }

  private:
    size_t capacity_;
    mutable std::mutex mu_;
    std::condition_variable cv_;
    std::deque<T> items_;
    bool closed_ = false;
};

}  // namespace skincap::firmware
