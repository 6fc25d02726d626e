// SPDX-License-Identifier: Apache-2.0
// skincap-camcheck: what the box's camera backend sees. Lists libcamera's cameras, opens the one
// selected (by model and index, or by id), configures it for the capture mode and, with
// --frames N, captures N frames in free-run mode (no trigger needed) and prints their timing.
// Exit 0 when it worked, 1 with the error on stderr (e.g. no camera), 2 for bad arguments.
//   skincap-camcheck [--model imx296] [--index 0] [--id ID] [--frames N] [--list]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "skincap/hal/libcamera/libcamera_camera.hpp"

namespace {

int usage() {
    std::fprintf(stderr,
                 "usage: skincap-camcheck [--model M] [--index N] [--id ID] [--frames N] "
                 "[--list]\n");
    return 2;
}

int fail(const skincap::Error& e) {
    std::fprintf(stderr, "skincap-camcheck: %s\n", e.message.c_str());
    return 1;
}

}  // namespace

int main(int argc, char** argv) {
    using namespace skincap::hal;
    libcamera::LibcameraCameraConfig config;
    config.name = "camcheck";
    int frames = 0;
    bool list = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const bool has_value = i + 1 < argc;
        if (a == "--list") {
            list = true;
        } else if (a == "--model" && has_value) {
            config.select.model = argv[++i];
        } else if (a == "--index" && has_value) {
            config.select.index = static_cast<uint32_t>(std::strtoul(argv[++i], nullptr, 10));
        } else if (a == "--id" && has_value) {
            config.select.id = argv[++i];
        } else if (a == "--frames" && has_value) {
            frames = std::atoi(argv[++i]);
        } else {
            return usage();
        }
    }

    auto session = libcamera::LibcameraSession::start();
    if (!session) {
        return fail(session.error());
    }
    const auto cams = (*session)->cameras();
    std::printf("libcamera sees %zu camera(s)\n", cams.size());
    for (const auto& c : cams) {
        std::printf("  %s  model %s\n", c.id.c_str(), c.model.c_str());
    }
    if (list) {
        return 0;
    }
    auto cam = libcamera::LibcameraCamera::open(*session, config);
    if (!cam) {
        return fail(cam.error());
    }
    CameraMode mode;  // the capture mode: 1456x1088 mono8
    mode.trigger = frames > 0 ? TriggerMode::free_run : TriggerMode::external;
    mode.frame_rate_hz = 30.0;
    if (auto st = (*cam)->configure(mode); !st) {
        return fail(st.error());
    }
    std::printf("%s: %s configured %dx%d %s, %u buffers\n", (*cam)->id().c_str(),
                (*cam)->info().id.c_str(), mode.size_px.width, mode.size_px.height,
                (*cam)->pixel_format().c_str(), (*cam)->mode().buffer_count);
    if (frames <= 0) {
        return 0;
    }
    if (auto st = (*cam)->start(); !st) {
        return fail(st.error());
    }
    int64_t prev_ns = 0;
    for (int k = 0; k < frames; ++k) {
        auto f = (*cam)->wait_frame(2'000'000'000);
        if (!f) {
            (void)(*cam)->stop();
            return fail(f.error());
        }
        const double dt_ms =
            prev_ns != 0 ? static_cast<double>(f->timestamp_ns() - prev_ns) / 1e6 : 0.0;
        prev_ns = f->timestamp_ns();
        std::printf("frame %llu  t %lld ns  dt %.3f ms  exposure %u us  mean %.1f\n",
                    static_cast<unsigned long long>(f->sequence()),
                    static_cast<long long>(f->timestamp_ns()), dt_ms, f->exposure_us(),
                    cv::mean(f->image())[0]);
    }
    (void)(*cam)->stop();
    const auto c = (*cam)->counters();
    std::printf("frames %llu  dropped %llu/%llu  restarts %llu\n",
                static_cast<unsigned long long>(c.frames),
                static_cast<unsigned long long>(c.dropped_no_buffer),
                static_cast<unsigned long long>(c.dropped_other),
                static_cast<unsigned long long>(c.restarts));
    return 0;
}
