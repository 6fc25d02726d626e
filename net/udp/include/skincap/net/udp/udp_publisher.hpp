// SPDX-License-Identifier: Apache-2.0
// The box's side of the stream: mesh frames and announces out over UDP, unicast or multicast.
//
// It never stalls the pipeline: the socket is non-blocking and each send is one sendto() from the
// calling (pipeline) thread; a datagram the kernel does not take (would block, no buffer space,
// any error) is counted and the rest of its frame dropped. There is no thread and no timer
// inside: the owner calls poll_announce(now) from its loop, and the clock that stamps transmit
// times is the one it passes in (the box's CLOCK_MONOTONIC, the clock of capture_ns).
// Not thread-safe: one thread publishes.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>

#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"
#include "skincap/net/wire/wire.hpp"

namespace skincap::net {

struct PublisherOptions {
    std::string destination;  // "ADDR:PORT": a unicast address or an IPv4 multicast group
    std::string
        interface_address;  // multicast: IPv4 address of the outbound interface ("": routes)
    int multicast_ttl = 1;  // multicast hops (1: stays on the link)
    bool multicast_loopback = true;   // multicast also delivered to receivers on this host
    std::string source_address;       // bind the sending socket here ("": any, ephemeral port)
    int send_buffer_bytes = 1 << 20;  // SO_SNDBUF (a whole frame's datagrams fit); 0: system's
};

struct PublisherCounters {
    uint64_t frames_sent = 0;     // every datagram of the frame was taken by the kernel
    uint64_t frames_dropped = 0;  // a send failed (the rest was not sent) or it did not encode
    uint64_t datagrams_sent = 0;
    uint64_t bytes_sent = 0;     // UDP payload bytes
    uint64_t send_failures = 0;  // datagrams not sent (would_block included)
    uint64_t would_block = 0;    // ... of which the socket buffer was full
    uint64_t announces_sent = 0;
    uint64_t encode_failures = 0;  // frames the wire encoder refused (MeshPublisher)
    std::string last_error;        // the latest failure, for the owner's log
};

// Byte level: sends already-encoded skincap datagrams, stamping each one's transmit time
// (stamp_transmit) just before its send.
class UdpPublisher {
  public:
    using Clock = std::function<int64_t()>;  // [ns] the box clock

    static Result<std::unique_ptr<UdpPublisher>> open(const PublisherOptions& options, Clock clock);
    ~UdpPublisher();
    UdpPublisher(const UdpPublisher&) = delete;
    UdpPublisher& operator=(const UdpPublisher&) = delete;

    // The datagrams of one frame, in order. True when all went out; false when a send failed (the
    // frame is counted dropped and its remaining datagrams are not sent).
    bool send_frame(std::span<std::vector<uint8_t>> datagrams);
    // One datagram (an announce, or anything the owner wants out). False on failure (counted).
    bool send_datagram(std::span<uint8_t> datagram);

    const PublisherCounters& counters() const { return counters_; }
    boost::asio::ip::udp::endpoint destination() const { return destination_; }
    boost::asio::ip::udp::endpoint local_endpoint() const;
    bool multicast() const { return destination_.address().is_multicast(); }
    int64_t now_ns() const { return clock_(); }

  private:
    UdpPublisher(Clock clock);
    bool send_one(std::span<uint8_t> datagram);

    Clock clock_;
    // Owned here only to construct the socket: every operation is a synchronous non-blocking
    // call, nothing runs the context.
    boost::asio::io_context io_;
    boost::asio::ip::udp::socket socket_;
    boost::asio::ip::udp::endpoint destination_;
    PublisherCounters counters_;
};

struct MeshPublisherOptions {
    PublisherOptions transport;
    EncoderConfig encoder;             // stream_id 0: a random one is chosen
    std::string box_name = "skincap";  // in the announce
    uint32_t frame_rate_mhz = 0;       // in the announce (60 fps = 60000)
    int64_t announce_period_ns = 1'000'000'000;
};

// What the pipeline (skincapd) and `skincap stream` use: encodes a frame (net::Encoder) and sends
// it through a UdpPublisher; sends an announce before the first frame and then every
// announce_period_ns (poll_announce). publish() never blocks and never fails loudly: an encode or
// send failure is counted and the frame dropped.
class MeshPublisher {
  public:
    static Result<std::unique_ptr<MeshPublisher>> open(const MeshPublisherOptions& options,
                                                       UdpPublisher::Clock clock);

    // meta.failed_sends is filled in from this publisher's counters. True if the frame went out.
    bool publish(const core::MeshFrame& frame, FrameHealth meta = {});
    // Sends the announce if announce_period_ns has passed since the last one (or none was sent).
    // Returns whether it sent one.
    bool poll_announce(int64_t now_ns);
    // Sends an announce now (e.g. right after start, so receivers learn the stream at once).
    bool send_announce();

    uint32_t stream_id() const { return encoder_.config().stream_id; }
    // The transport's counters with this publisher's encode_failures.
    PublisherCounters counters() const;
    UdpPublisher& transport() { return *udp_; }

  private:
    MeshPublisher(const MeshPublisherOptions& options, Encoder encoder,
                  std::unique_ptr<UdpPublisher> udp)
        : options_(options), encoder_(std::move(encoder)), udp_(std::move(udp)) {}
    MeshPublisherOptions options_;
    Encoder encoder_;
    std::unique_ptr<UdpPublisher> udp_;
    uint32_t vertex_count_ = 0;
    int64_t last_announce_ns_ = 0;
    bool announced_ = false;
    uint64_t encode_failures_ = 0;
    uint64_t announces_sent_ = 0;
    std::string last_encode_error_;
};

// A random non-zero stream id (std::random_device): a new one per session of the box.
uint32_t random_stream_id();

}  // namespace skincap::net
