// SPDX-License-Identifier: Apache-2.0
// Parsing of "ADDR:PORT" (udp_endpoint.hpp).
#include "skincap/net/udp/udp_endpoint.hpp"

#include <charconv>
#include <string>

namespace skincap::net {

namespace ip = boost::asio::ip;

Result<ip::udp::endpoint> parse_udp_endpoint(std::string_view text, std::string_view what) {
    const std::string name = std::string(what) + " '" + std::string(text) + "'";
    const size_t colon = text.rfind(':');
    if (colon == std::string_view::npos || colon + 1 >= text.size())
        return make_error(Errc::invalid_argument, name + ": expected ADDR:PORT");
    std::string_view host = text.substr(0, colon);
    const std::string_view port_text = text.substr(colon + 1);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
        host = host.substr(1, host.size() - 2);
    unsigned port = 0;
    const auto [end, ec] =
        std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
    if (ec != std::errc() || end != port_text.data() + port_text.size() || port > 65535)
        return make_error(Errc::invalid_argument,
                          name + ": port '" + std::string(port_text) + "' is not 0..65535");
    boost::system::error_code aec;
    const ip::address addr = ip::make_address(std::string(host), aec);
    if (aec)
        return make_error(Errc::invalid_argument,
                          name + ": '" + std::string(host) + "' is not an IP address");
    return ip::udp::endpoint(addr, uint16_t(port));
}

Result<ip::address_v4> parse_interface_address(std::string_view text, std::string_view what) {
    if (text.empty())
        return ip::address_v4::any();
    boost::system::error_code ec;
    const ip::address_v4 a = ip::make_address_v4(std::string(text), ec);
    if (ec)
        return make_error(Errc::invalid_argument, std::string(what) + " '" + std::string(text) +
                                                      "' is not an IPv4 interface address");
    return a;
}

}  // namespace skincap::net
