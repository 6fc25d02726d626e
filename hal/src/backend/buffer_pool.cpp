// SPDX-License-Identifier: Apache-2.0
#include "skincap/hal/backend/buffer_pool.hpp"

namespace skincap::hal {

std::shared_ptr<BufferPool> BufferPool::create(uint32_t count, cv::Size size, int type) {
    return std::shared_ptr<BufferPool>(new BufferPool(count, size, type));
}

BufferPool::BufferPool(uint32_t count, cv::Size size, int type)
    : buffers_(count), in_use_(count, 0) {
    free_.reserve(count);
    for (uint32_t i = 0; i < count; ++i) {
        buffers_[i].create(size, type);
        buffers_[i].setTo(0);            // touch the pages now, not on the first frame
        free_.push_back(count - 1 - i);  // hands out 0, 1, 2, ... first
    }
}

std::optional<uint32_t> BufferPool::acquire() {
    std::lock_guard lock(mu_);
    if (free_.empty()) {
        return std::nullopt;
    }
    const uint32_t i = free_.back();
    free_.pop_back();
    in_use_[i] = 1;
    return i;
}

Frame BufferPool::make_frame(uint32_t index, const FrameInfo& info) {
    return Frame(shared_from_this(), index, buffers_[index], info);
}

void BufferPool::recycle(uint32_t index) noexcept {
    std::lock_guard lock(mu_);
    if (index < in_use_.size() && in_use_[index] != 0) {
        in_use_[index] = 0;
        free_.push_back(index);
    }
}

uint32_t BufferPool::free_count() const {
    std::lock_guard lock(mu_);
    return static_cast<uint32_t>(free_.size());
}

}  // namespace skincap::hal
