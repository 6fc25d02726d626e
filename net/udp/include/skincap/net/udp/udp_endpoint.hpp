// SPDX-License-Identifier: Apache-2.0
// "ADDR:PORT" as given on a command line or in a config, to an Asio UDP endpoint. IPv4
// ("127.0.0.1:5005", "239.1.2.3:5005") and bracketed IPv6 ("[::1]:5005"); names are not resolved
// (a box on set has no DNS to rely on).
#pragma once

#include <string_view>

#include <boost/asio/ip/udp.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::net {

// `what` names the option or field in error messages (e.g. "--listen").
Result<boost::asio::ip::udp::endpoint> parse_udp_endpoint(std::string_view text,
                                                          std::string_view what);

// An IPv4 interface address ("" = let the system choose, returned as 0.0.0.0).
Result<boost::asio::ip::address_v4> parse_interface_address(std::string_view text,
                                                            std::string_view what);

}  // namespace skincap::net
