// SPDX-License-Identifier: Apache-2.0
// UDP publisher (udp_publisher.hpp): non-blocking sends, failures counted, never thrown.
#include "skincap/net/udp/udp_publisher.hpp"

#include <algorithm>
#include <random>

#include <boost/asio/ip/multicast.hpp>
#include <boost/asio/socket_base.hpp>

#include "skincap/net/udp/udp_endpoint.hpp"

namespace skincap::net {

namespace ip = boost::asio::ip;

namespace {

Error socket_error(const std::string& what, const boost::system::error_code& ec) {
    return make_error(Errc::io_error, what + ": " + ec.message());
}

}  // namespace

uint32_t random_stream_id() {
    std::random_device rd;
    uint32_t id = 0;
    while (id == 0)
        id = rd();
    return id;
}

UdpPublisher::UdpPublisher(Clock clock) : clock_(std::move(clock)), socket_(io_) {}

UdpPublisher::~UdpPublisher() {
    boost::system::error_code ec;
    socket_.close(ec);
}

Result<std::unique_ptr<UdpPublisher>> UdpPublisher::open(const PublisherOptions& options,
                                                         Clock clock) {
    if (!clock)
        return make_error(Errc::invalid_argument, "publisher: no clock given");
    auto dest = parse_udp_endpoint(options.destination, "destination");
    if (!dest)
        return dest.error();
    auto iface = parse_interface_address(options.interface_address, "interface");
    if (!iface)
        return iface.error();
    std::unique_ptr<UdpPublisher> p(new UdpPublisher(std::move(clock)));
    p->destination_ = *dest;
    const std::string to = "publisher to " + options.destination;
    boost::system::error_code ec;
    auto& s = p->socket_;
    if (s.open(dest->protocol(), ec); ec)
        return socket_error(to + ": socket", ec);
    // Non-blocking: a full socket buffer is a counted drop, never a stalled pipeline.
    if (s.non_blocking(true, ec); ec)
        return socket_error(to + ": non-blocking mode", ec);
    if (options.send_buffer_bytes > 0) {
        if (s.set_option(boost::asio::socket_base::send_buffer_size(options.send_buffer_bytes), ec);
            ec)
            return socket_error(to + ": SO_SNDBUF", ec);
    }
    if (!options.source_address.empty()) {
        auto src = parse_udp_endpoint(options.source_address, "source address");
        if (!src)
            return src.error();
        if (s.bind(*src, ec); ec)
            return socket_error(to + ": bind to " + options.source_address, ec);
    }
    if (dest->address().is_multicast()) {
        if (dest->address().is_v4()) {
            if (!iface->is_unspecified()) {
                if (s.set_option(ip::multicast::outbound_interface(*iface), ec); ec)
                    return socket_error(to + ": outbound interface " + options.interface_address,
                                        ec);
            }
        } else if (!iface->is_unspecified()) {
            return make_error(Errc::not_supported,
                              to + ": an interface address is for IPv4 multicast only");
        }
        if (s.set_option(ip::multicast::hops(options.multicast_ttl), ec); ec)
            return socket_error(to + ": multicast TTL " + std::to_string(options.multicast_ttl),
                                ec);
        if (s.set_option(ip::multicast::enable_loopback(options.multicast_loopback), ec); ec)
            return socket_error(to + ": multicast loopback", ec);
    } else if (!options.interface_address.empty()) {
        return make_error(Errc::invalid_argument,
                          to + ": --interface is for a multicast destination (unicast follows "
                               "the routing table)");
    }
    return p;
}

ip::udp::endpoint UdpPublisher::local_endpoint() const {
    boost::system::error_code ec;
    return socket_.local_endpoint(ec);
}

bool UdpPublisher::send_one(std::span<uint8_t> datagram) {
    // Stamped right before the send, so receive - transmit is the path, not the queue behind us.
    if (auto s = stamp_transmit(datagram, clock_()); !s) {
        ++counters_.send_failures;
        counters_.last_error = "stamp: " + s.error().message;
        return false;
    }
    boost::system::error_code ec;
    const size_t n =
        socket_.send_to(boost::asio::buffer(datagram.data(), datagram.size()), destination_, 0, ec);
    if (ec || n != datagram.size()) {
        ++counters_.send_failures;
        if (ec == boost::asio::error::would_block || ec == boost::asio::error::try_again ||
            ec == boost::asio::error::no_buffer_space)
            ++counters_.would_block;
        counters_.last_error = "send of " + std::to_string(datagram.size()) + " bytes to " +
                               destination_.address().to_string() + ":" +
                               std::to_string(destination_.port()) + ": " +
                               (ec ? ec.message() : std::string("short send"));
        return false;
    }
    ++counters_.datagrams_sent;
    counters_.bytes_sent += n;
    return true;
}

bool UdpPublisher::send_datagram(std::span<uint8_t> datagram) {
    return send_one(datagram);
}

bool UdpPublisher::send_frame(std::span<std::vector<uint8_t>> datagrams) {
    for (auto& d : datagrams) {
        if (!send_one(d)) {
            // The kernel is behind: the rest of this frame would only deepen the backlog.
            ++counters_.frames_dropped;
            return false;
        }
    }
    ++counters_.frames_sent;
    return true;
}

// ---------------------------------------------------------------------------------------------

Result<std::unique_ptr<MeshPublisher>> MeshPublisher::open(const MeshPublisherOptions& options,
                                                           UdpPublisher::Clock clock) {
    MeshPublisherOptions o = options;
    if (o.encoder.stream_id == 0)
        o.encoder.stream_id = random_stream_id();
    auto enc = Encoder::create(o.encoder);
    if (!enc)
        return enc.error();
    Announce probe;  // the box name is checked here, not on every announce
    probe.stream_id = o.encoder.stream_id;
    probe.box_name = o.box_name;
    if (auto a = encode_announce(probe); !a)
        return make_error(Errc::invalid_argument,
                          "box name '" + o.box_name + "': " + a.error().message);
    auto udp = UdpPublisher::open(o.transport, std::move(clock));
    if (!udp)
        return udp.error();
    return std::unique_ptr<MeshPublisher>(new MeshPublisher(o, std::move(*enc), std::move(*udp)));
}

PublisherCounters MeshPublisher::counters() const {
    PublisherCounters c = udp_->counters();
    c.encode_failures = encode_failures_;
    c.frames_dropped += encode_failures_;
    c.announces_sent = announces_sent_;
    if (c.last_error.empty())
        c.last_error = last_encode_error_;
    return c;
}

bool MeshPublisher::send_announce() {
    Announce a;
    a.stream_id = encoder_.config().stream_id;
    a.box_name = options_.box_name;
    a.frame_rate_mhz = options_.frame_rate_mhz;
    a.vertex_count = vertex_count_;
    a.topology_id = encoder_.topology_id();
    a.keyframe_interval = uint16_t(std::min<uint32_t>(encoder_.config().keyframe_interval, 65535));
    a.max_payload_bytes = uint16_t(encoder_.config().max_payload_bytes);
    a.last_frame_id = encoder_.last_frame_id();
    auto bytes = encode_announce(a);
    announced_ = true;
    last_announce_ns_ = udp_->now_ns();
    if (!bytes) {
        last_encode_error_ = "announce: " + bytes.error().message;
        return false;
    }
    if (!udp_->send_datagram(*bytes))
        return false;
    ++announces_sent_;
    return true;
}

bool MeshPublisher::poll_announce(int64_t now_ns) {
    if (announced_ && now_ns - last_announce_ns_ < options_.announce_period_ns)
        return false;
    return send_announce();
}

bool MeshPublisher::publish(const core::MeshFrame& frame, FrameHealth meta) {
    meta.failed_sends = uint32_t(udp_->counters().send_failures);
    auto datagrams = encoder_.encode(frame, meta);
    if (!datagrams) {
        ++encode_failures_;
        last_encode_error_ =
            "frame " + std::to_string(frame.frame_index) + ": " + datagrams.error().message;
        return false;
    }
    vertex_count_ = uint32_t(frame.pos_mm.size());
    // The announce goes first (and then once a period), so a receiver knows the stream before
    // this frame's keyframe.
    poll_announce(udp_->now_ns());
    return udp_->send_frame(*datagrams);
}

}  // namespace skincap::net
