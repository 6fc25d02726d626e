// SPDX-License-Identifier: Apache-2.0
// A captured frame: a view on one of the camera's buffers, handed back to the camera when the
// Frame is released or destroyed (rpicam-apps' CompletedRequest). Move-only: one owner per buffer.
#pragma once

#include <cstdint>
#include <memory>

#include <opencv2/core.hpp>

namespace skincap::hal {

struct FrameInfo {
    uint64_t sequence = 0;  // camera frame counter since start(); gaps mean frames lost inside it
    int64_t timestamp_ns = 0;  // sensor timestamp, start of exposure [ns, the camera's Clock]
    uint32_t exposure_us = 0;  // exposure actually used [us]
    double gain = 1.0;         // analogue gain actually used
};

// Where a released buffer goes back to, implemented by each backend (a sim pool, a libcamera
// request queue). recycle() may run on any thread and must not block for long.
class BufferRecycler {
  public:
    virtual void recycle(uint32_t buffer_index) noexcept = 0;

  protected:
    ~BufferRecycler() = default;
};

class Frame {
  public:
    Frame() = default;
    // For backends. owner stays alive as long as the frame, so a frame may outlive its camera.
    Frame(std::shared_ptr<BufferRecycler> owner, uint32_t buffer_index, cv::Mat image,
          const FrameInfo& info)
        : owner_(std::move(owner)), buffer_(buffer_index), image_(std::move(image)), info_(info) {}
    Frame(Frame&& o) noexcept { *this = std::move(o); }
    Frame& operator=(Frame&& o) noexcept {
        if (this != &o) {
            release();
            owner_ = std::move(o.owner_);
            buffer_ = o.buffer_;
            image_ = std::move(o.image_);
            info_ = o.info_;
        }
        return *this;
    }
    Frame(const Frame&) = delete;
    Frame& operator=(const Frame&) = delete;
    ~Frame() { release(); }

    bool valid() const { return owner_ != nullptr; }
    const FrameInfo& info() const { return info_; }
    uint64_t sequence() const { return info_.sequence; }
    int64_t timestamp_ns() const { return info_.timestamp_ns; }
    uint32_t exposure_us() const { return info_.exposure_us; }
    // CV_8UC1 view on the camera's buffer: valid until release(); clone() to keep the pixels.
    const cv::Mat& image() const { return image_; }

    // Gives the buffer back to the camera. Idempotent.
    void release() noexcept {
        if (owner_ != nullptr) {
            image_.release();
            owner_->recycle(buffer_);
            owner_.reset();
        }
    }

  private:
    std::shared_ptr<BufferRecycler> owner_;
    uint32_t buffer_ = 0;
    cv::Mat image_;
    FrameInfo info_;
};

}  // namespace skincap::hal
