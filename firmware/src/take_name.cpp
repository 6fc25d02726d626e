// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/take_name.hpp"

#include <ctime>
#include <regex>

namespace skincap::firmware {

bool valid_take_name(const std::string& name) {
    static const std::regex re("[A-Za-z0-9][A-Za-z0-9._-]{0,63}");
    return std::regex_match(name, re);
}

std::string utc_stamp() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
    return buf;
}

}  // namespace skincap::firmware
