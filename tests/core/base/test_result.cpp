// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/base/result.hpp"

#include <gtest/gtest.h>

namespace skincap {
namespace {

Result<int> parse_positive(int x) {
    if (x <= 0)
        return make_error(Errc::invalid_argument, "x must be positive");
    return x;
}

TEST(Result, CarriesValueOrError) {
    auto good = parse_positive(3);
    ASSERT_TRUE(good.ok());
    EXPECT_EQ(*good, 3);
    auto bad = parse_positive(-1);
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.error().code, Errc::invalid_argument);
    EXPECT_EQ(bad.error().message, "x must be positive");
    EXPECT_STREQ(errc_name(bad.error().code), "invalid argument");
}

TEST(Result, VoidStatus) {
    Status s;
    EXPECT_TRUE(s.ok());
    Status e = make_error(Errc::timeout, "late");
    EXPECT_FALSE(e.ok());
    EXPECT_EQ(e.error().code, Errc::timeout);
}

// Reading the value of an error (or the error of a value) is a bug: asserted in every build, with
// the reason on stderr, never thrown (core, hal and net do not throw).
TEST(ResultDeathTest, ValueOfAnErrorAborts) {
    const auto bad = parse_positive(-1);
    EXPECT_DEATH((void)bad.value(), "Result::value\\(\\) of an error");
    EXPECT_DEATH((void)*parse_positive(0), "Result::value\\(\\) of an error");
    const auto good = parse_positive(2);
    EXPECT_DEATH((void)good.error(), "Result::error\\(\\) of a value");
}

}  // namespace
}  // namespace skincap
