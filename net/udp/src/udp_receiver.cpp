// SPDX-License-Identifier: Apache-2.0
// UDP receiver (udp_receiver.hpp): bind or join, then poll() + non-blocking recv until drained.
#include "skincap/net/udp/udp_receiver.hpp"

#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <chrono>

#include <boost/asio/ip/multicast.hpp>
#include <boost/asio/socket_base.hpp>

#include "skincap/net/udp/udp_endpoint.hpp"

namespace skincap::net {

namespace ip = boost::asio::ip;

namespace {
constexpr size_t kMaxDatagram = 65536;  // > the largest UDP payload: nothing is ever truncated

Error socket_error(const std::string& what, const boost::system::error_code& ec) {
    return make_error(ec == boost::asio::error::address_in_use ? Errc::unavailable : Errc::io_error,
                      what + ": " + ec.message());
}
}  // namespace

UdpReceiver::UdpReceiver() : socket_(io_), buf_(kMaxDatagram) {}

UdpReceiver::~UdpReceiver() {
    boost::system::error_code ec;
    socket_.close(ec);
}

int64_t UdpReceiver::now_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

Result<std::unique_ptr<UdpReceiver>> UdpReceiver::open(const ReceiverOptions& options) {
    auto ep = parse_udp_endpoint(options.listen, "listen address");
    if (!ep)
        return ep.error();
    auto iface = parse_interface_address(options.interface_address, "interface");
    if (!iface)
        return iface.error();
    std::unique_ptr<UdpReceiver> r(new UdpReceiver());
    const std::string at = "receiver on " + options.listen;
    boost::system::error_code ec;
    auto& s = r->socket_;
    if (s.open(ep->protocol(), ec); ec)
        return socket_error(at + ": socket", ec);
    if (s.non_blocking(true, ec); ec)
        return socket_error(at + ": non-blocking mode", ec);
    if (options.receive_buffer_bytes > 0) {
        // A burst of frames waits in the kernel while the reader writes files.
        if (s.set_option(
                boost::asio::socket_base::receive_buffer_size(options.receive_buffer_bytes), ec);
            ec)
            return socket_error(at + ": SO_RCVBUF", ec);
    }
    r->multicast_ = ep->address().is_multicast();
    if (r->multicast_) {
        if (!ep->address().is_v4())
            return make_error(Errc::not_supported, at + ": IPv6 multicast is not supported");
        // Several receivers on one host may listen to one group.
        if (s.set_option(boost::asio::socket_base::reuse_address(true), ec); ec)
            return socket_error(at + ": SO_REUSEADDR", ec);
        // Bound to the group: only this group's datagrams arrive on the port.
        if (s.bind(*ep, ec); ec)
            return socket_error(at + ": bind", ec);
        if (s.set_option(ip::multicast::join_group(ep->address().to_v4(), *iface), ec); ec)
            return socket_error(
                at + ": join group on interface " +
                    (iface->is_unspecified() ? std::string("(default)") : iface->to_string()),
                ec);
    } else {
        if (!options.interface_address.empty())
            return make_error(Errc::invalid_argument,
                              at + ": --interface is for a multicast group (bind a unicast "
                                   "address instead)");
        if (s.bind(*ep, ec); ec)
            return socket_error(at + ": bind", ec);
    }
    return r;
}

ip::udp::endpoint UdpReceiver::local_endpoint() const {
    boost::system::error_code ec;
    return socket_.local_endpoint(ec);
}

int UdpReceiver::receive_buffer_bytes() const {
    boost::asio::socket_base::receive_buffer_size opt;
    boost::system::error_code ec;
    socket_.get_option(opt, ec);
    return ec ? 0 : opt.value();
}

size_t UdpReceiver::poll(int64_t timeout_ns, const Handler& handler, size_t max_batch) {
    pollfd pfd{};
    pfd.fd = socket_.native_handle();
    pfd.events = POLLIN;
    const int timeout_ms = int(std::clamp<int64_t>((timeout_ns + 999'999) / 1'000'000, 0, 60'000));
    const int ready = ::poll(&pfd, 1, timeout_ms);
    if (ready <= 0)
        return 0;  // timeout or EINTR (a signal: the caller checks its flag)
    size_t n = 0;
    while (n < max_batch) {
        const ssize_t got = ::recv(pfd.fd, buf_.data(), buf_.size(), MSG_DONTWAIT);
        if (got < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK)
                break;
            if (errno == EINTR)
                continue;
            ++counters_.receive_errors;  // e.g. ECONNREFUSED from a queued ICMP error
            break;
        }
        const int64_t t = now_ns();
        ++counters_.datagrams;
        counters_.bytes += size_t(got);
        handler(std::span<const uint8_t>(buf_.data(), size_t(got)), t);
        ++n;
    }
    return n;
}

}  // namespace skincap::net
