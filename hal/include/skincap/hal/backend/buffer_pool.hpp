// SPDX-License-Identifier: Apache-2.0
// For backends that own their frame memory (sim, replay): a fixed set of image buffers allocated
// once, handed out per frame and returned by Frame::release(). No allocation per frame.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/hal/frame.hpp"

namespace skincap::hal {

class BufferPool final : public BufferRecycler, public std::enable_shared_from_this<BufferPool> {
  public:
    // Frames keep the pool alive through their shared_ptr, so it may outlive its camera.
    static std::shared_ptr<BufferPool> create(uint32_t count, cv::Size size, int type = CV_8UC1);

    // A free buffer's index, or none when the application holds them all.
    std::optional<uint32_t> acquire();
    // The buffer itself: write into it between acquire() and make_frame().
    cv::Mat& buffer(uint32_t index) { return buffers_[index]; }
    // Wraps an acquired buffer in a Frame (a view, no copy) that gives it back when released.
    Frame make_frame(uint32_t index, const FrameInfo& info);
    // Returns an acquired buffer without making a frame of it.
    void recycle(uint32_t index) noexcept override;

    uint32_t size() const { return static_cast<uint32_t>(buffers_.size()); }
    uint32_t free_count() const;

  private:
    BufferPool(uint32_t count, cv::Size size, int type);
    std::vector<cv::Mat> buffers_;
    mutable std::mutex mu_;
    std::vector<uint32_t> free_;   // capacity reserved for all: recycle never allocates
    std::vector<uint8_t> in_use_;  // guards against a buffer returned twice
};

}  // namespace skincap::hal
