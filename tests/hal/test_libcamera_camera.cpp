// SPDX-License-Identifier: Apache-2.0
// The libcamera backend as far as it runs without a camera: selection by model, index and id
// (with the message naming what was looked for), and, on a machine with no camera, open()'s
// not_found. The real-camera paths (configure, capture, restart) need the box: skipped here.
#include <gtest/gtest.h>

#include "skincap/hal/libcamera/libcamera_camera.hpp"

namespace skincap::hal::libcamera {
namespace {

const std::vector<CameraInfo> kTwo{
    {"/base/soc/i2c0mux/i2c@1/imx296@1a", "imx296"},
    {"/base/soc/i2c0mux/i2c@0/imx296@1a", "IMX296"},
    {"/base/usb/uvc", "HD Webcam"},
};

TEST(SelectCamera, ByModelAndIndexOrderedById) {
    EXPECT_EQ(select_camera(kTwo, {"", "imx296", 0}).value(), 1u);  // i2c@0 sorts first
    EXPECT_EQ(select_camera(kTwo, {"", "IMX296", 1}).value(), 0u);  // case-insensitive
    EXPECT_EQ(select_camera(kTwo, {"", "hd webcam", 0}).value(), 2u);
}

TEST(SelectCamera, ByIdIgnoringModel) {
    EXPECT_EQ(select_camera(kTwo, {"/base/usb/uvc", "imx296", 5}).value(), 2u);
    auto r = select_camera(kTwo, {"/nope", "imx296", 0});
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::not_found);
    EXPECT_NE(r.error().message.find("no camera with id '/nope'"), std::string::npos);
}

TEST(SelectCamera, MissingNamesWhatWasLookedForAndWhatIsSeen) {
    auto r = select_camera(kTwo, {"", "imx296", 2});
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::not_found);
    EXPECT_EQ(r.error().message,
              "no camera with model 'imx296' (index 2) found; libcamera sees 3 cameras: "
              "/base/soc/i2c0mux/i2c@1/imx296@1a (imx296), /base/soc/i2c0mux/i2c@0/imx296@1a "
              "(IMX296), /base/usb/uvc (HD Webcam)");
    EXPECT_EQ(select_camera({}, {"", "imx296", 0}).error().message,
              "no camera with model 'imx296' found; libcamera sees 0 cameras");
}

TEST(LibcameraCamera, NoCameraIsAClearError) {
    auto session = LibcameraSession::start();
    ASSERT_TRUE(session.ok()) << session.error().message;
    if (!(*session)->cameras().empty()) {
        GTEST_SKIP() << "cameras present: the no-camera path is not reachable here";
    }
    LibcameraCameraConfig c;
    c.name = "left";
    auto cam = LibcameraCamera::open(*session, c);
    ASSERT_FALSE(cam.ok());
    EXPECT_EQ(cam.error().code, Errc::not_found);
    EXPECT_EQ(cam.error().message,
              "left: no camera with model 'imx296' found; libcamera sees 0 cameras");
    EXPECT_EQ(LibcameraCamera::open(nullptr, c).error().code, Errc::invalid_argument);
}

}  // namespace
}  // namespace skincap::hal::libcamera
