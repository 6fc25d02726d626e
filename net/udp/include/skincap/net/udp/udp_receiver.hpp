// SPDX-License-Identifier: Apache-2.0
// The workstation's side of the stream: a UDP socket bound to a unicast address, or joined to an
// IPv4 multicast group on a chosen interface, that hands each datagram with its receive time to the
// caller (who feeds a StreamReceiver, stream_receiver.hpp).
//
// Receive times are CLOCK_MONOTONIC of the workstation (std::chrono::steady_clock), read right
// after the datagram leaves the kernel: immune to NTP steps; the box-to-workstation offset is
// estimated from them (clock_offset.hpp), so no common clock is needed. Datagrams queued behind a
// busy reader are stamped when read, which errs on the late side (higher latency, never lower).
// No thread inside: the owner calls poll() in its loop. Not thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::net {

struct ReceiverOptions {
    // "ADDR:PORT": a local address to bind ("0.0.0.0:5005", "127.0.0.1:5005"), or an IPv4
    // multicast group to join ("239.1.2.3:5005", bound to the group so only it arrives).
    std::string listen;
    std::string interface_address;       // multicast: IPv4 address of the interface to join on
    int receive_buffer_bytes = 8 << 20;  // SO_RCVBUF: seconds of stream (the kernel caps it)
};

struct ReceiverCounters {
    uint64_t datagrams = 0;
    uint64_t bytes = 0;
    uint64_t receive_errors = 0;  // recvmsg failures (e.g. an ICMP error queued on the socket)
};

class UdpReceiver {
  public:
    using Handler = std::function<void(std::span<const uint8_t> datagram, int64_t receive_ns)>;

    static Result<std::unique_ptr<UdpReceiver>> open(const ReceiverOptions& options);
    ~UdpReceiver();
    UdpReceiver(const UdpReceiver&) = delete;
    UdpReceiver& operator=(const UdpReceiver&) = delete;

    // Waits up to timeout_ns for a datagram, then hands every datagram already queued (at most
    // max_batch) to `handler`. Returns how many; 0 on timeout or an interrupting signal (EINTR),
    // so a signal handler's flag is seen at once.
    size_t poll(int64_t timeout_ns, const Handler& handler, size_t max_batch = 1024);

    // The receive clock: CLOCK_MONOTONIC [ns].
    static int64_t now_ns();

    boost::asio::ip::udp::endpoint local_endpoint() const;
    bool multicast() const { return multicast_; }
    const ReceiverCounters& counters() const { return counters_; }
    int receive_buffer_bytes() const;  // as granted by the kernel

  private:
    UdpReceiver();
    boost::asio::io_context io_;  // constructs the socket; nothing runs it
    boost::asio::ip::udp::socket socket_;
    bool multicast_ = false;
    ReceiverCounters counters_;
    std::vector<uint8_t> buf_;  // one datagram, the largest UDP payload
};

}  // namespace skincap::net
