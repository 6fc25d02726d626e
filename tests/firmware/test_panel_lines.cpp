// SPDX-License-Identifier: Apache-2.0
// The panel on real lines (firmware's open_button / open_status_led): no gpio chip on the build
// machines, so a build with libgpiod reports the missing chip by name, and a build without it
// (SKINCAP_WITH_GPIOD=OFF) says it has no gpio lines.
#include "skincap/firmware/panel_lines.hpp"

#include <gtest/gtest.h>

namespace skincap::firmware {
namespace {

TEST(PanelLines, OpenButtonOnAMissingChipNamesIt) {
    auto b = open_button("skincap-no-such-chip", "17", {}, {});
    ASSERT_FALSE(b.ok());
    EXPECT_EQ(b.error().code, have_gpio_lines() ? Errc::not_found : Errc::not_supported);
    EXPECT_NE(b.error().message.find("button"), std::string::npos) << b.error().message;
    EXPECT_NE(b.error().message.find("'skincap-no-such-chip'"), std::string::npos)
        << b.error().message;
    EXPECT_NE(b.error().message.find("'17'"), std::string::npos) << b.error().message;
}

TEST(PanelLines, OpenStatusLedOnAMissingChipNamesIt) {
    auto l = open_status_led("skincap-no-such-chip", "GPIO27", false);
    ASSERT_FALSE(l.ok());
    EXPECT_EQ(l.error().code, have_gpio_lines() ? Errc::not_found : Errc::not_supported);
    EXPECT_NE(l.error().message.find("status led"), std::string::npos) << l.error().message;
    EXPECT_NE(l.error().message.find("'skincap-no-such-chip'"), std::string::npos)
        << l.error().message;
    EXPECT_NE(l.error().message.find("'GPIO27'"), std::string::npos) << l.error().message;
}

TEST(PanelLines, ABuildWithoutGpiodSaysSo) {
    if (have_gpio_lines()) {
        GTEST_SKIP() << "built with SKINCAP_WITH_GPIOD";
    }
    auto b = open_button("gpiochip0", "17", {}, {});
    ASSERT_FALSE(b.ok());
    EXPECT_NE(b.error().message.find("SKINCAP_WITH_GPIOD=OFF"), std::string::npos)
        << b.error().message;
}

}  // namespace
}  // namespace skincap::firmware
