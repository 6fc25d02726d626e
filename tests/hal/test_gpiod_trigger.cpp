// SPDX-License-Identifier: Apache-2.0
// The gpiod trigger: the line trigger (tests/hal/test_line_trigger.cpp) on the lines it opens, and
// the errors for a missing chip or line (no gpio chip on the build machines).
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>

#include "skincap/hal/gpiod/gpiod_trigger.hpp"
#include "skincap/hal/sim/gpio_lines.hpp"

namespace skincap::hal::gpiod {
namespace {

TEST(GpiodTrigger, IsALineTriggerOnSimLinesToo) {
    auto t = GpiodTrigger::create({}, std::make_unique<sim::RecordingLine>(16), nullptr);
    ASSERT_TRUE(t.ok()) << t.error().message;
    EXPECT_EQ((*t)->id(), "gpiod-trigger");
    EXPECT_NE((*t)->scheduler(), nullptr);
}

TEST(GpiodTrigger, NeedsALine) {
    EXPECT_EQ(GpiodTrigger::create({}, nullptr, nullptr).error().code, Errc::invalid_argument);
    EXPECT_EQ(GpiodTrigger::open({}).error().code, Errc::invalid_argument);
}

TEST(GpiodTrigger, MissingChipNamesChipAndLine) {
    GpiodTriggerConfig c;
    c.chip = "skincap-no-such-chip";
    c.output_line = "17";
    auto t = GpiodTrigger::open(c);
    ASSERT_FALSE(t.ok());
    EXPECT_EQ(t.error().code, Errc::not_found);
    EXPECT_NE(t.error().message.find("'skincap-no-such-chip'"), std::string::npos)
        << t.error().message;
    EXPECT_NE(t.error().message.find("'17'"), std::string::npos) << t.error().message;
    EXPECT_NE(t.error().message.find("gpio chips present"), std::string::npos);
}

TEST(GpiodTrigger, MissingLineNamesChipAndLine) {
    if (!std::filesystem::exists("/dev/gpiochip0")) {
        GTEST_SKIP() << "no /dev/gpiochip0 here (gpio-sim is not loaded)";
    }
    GpiodTriggerConfig c;
    c.chip = "gpiochip0";
    c.output_line = "skincap-no-such-line";
    auto t = GpiodTrigger::open(c);
    ASSERT_FALSE(t.ok());
    EXPECT_EQ(t.error().code, Errc::not_found);
    EXPECT_NE(t.error().message.find("'skincap-no-such-line'"), std::string::npos);
    EXPECT_NE(t.error().message.find("gpiochip0"), std::string::npos);
    c.output_line = "100000";
    t = GpiodTrigger::open(c);
    ASSERT_FALSE(t.ok());
    EXPECT_EQ(t.error().code, Errc::not_found);
    EXPECT_NE(t.error().message.find("100000"), std::string::npos);
}

}  // namespace
}  // namespace skincap::hal::gpiod
