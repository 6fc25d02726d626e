// SPDX-License-Identifier: Apache-2.0
// The control channel's server (control_server.hpp): a non-blocking TCP listener and its
// connections, all driven by poll(); one request is handled at a time per connection, and a
// connection reads no further request while its reply is still being sent.
#include "skincap/net/control/control_server.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <netinet/in.h>
#include <netinet/tcp.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <exception>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

namespace skincap::net::control {

namespace ip = boost::asio::ip;

namespace {

int64_t now_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// Challenges of the last connections: a request MAC'd over one of them is a replay from an
// earlier connection, told apart from a wrong key (either way refused).
constexpr size_t kRecentChallenges = 16;

struct Connection {
    int fd = -1;
    Challenge challenge{};
    uint64_t next_seq = 1;
    std::vector<uint8_t> in;   // bytes received, not yet a whole frame (or waiting for out)
    std::vector<uint8_t> out;  // the hello or reply being sent
    size_t out_off = 0;
    int64_t deadline_ns = 0;  // idle timeout
    bool closed = false;
};

}  // namespace

struct ControlServer::Impl {
    ControlServerOptions options;
    Handler handler;
    boost::asio::io_context io;  // constructs the acceptor; nothing runs it
    ip::tcp::acceptor acceptor{io};
    std::vector<Connection> conns;
    std::array<Challenge, kRecentChallenges> recent{};
    size_t recent_count = 0, recent_next = 0;
    std::vector<uint8_t> scratch = std::vector<uint8_t>(8192);

    struct Atomics {
        std::atomic<uint64_t> connections{0}, refused_connections{0}, requests{0}, replies{0},
            oversized{0}, bad_magic{0}, bad_mac{0}, replayed{0}, malformed{0}, unexpected_kind{0},
            timeouts{0};
        std::atomic<size_t> open{0};
    } c;

    size_t in_cap() const { return 2 * (kPrefixBytes + options.max_request_bytes); }

    void close(Connection& k) {
        if (k.fd >= 0)
            ::close(k.fd);
        k.fd = -1;
        k.closed = true;
    }

    void count(Reject r) {
        switch (r) {
            case Reject::oversized:
                ++c.oversized;
                break;
            case Reject::bad_magic:
                ++c.bad_magic;
                break;
            case Reject::bad_mac:
                ++c.bad_mac;
                break;
            case Reject::replayed:
                ++c.replayed;
                break;
            case Reject::malformed:
                ++c.malformed;
                break;
            case Reject::unexpected_kind:
                ++c.unexpected_kind;
                break;
        }
    }

    void accept_all(int64_t now) {
        for (;;) {
            const int fd =
                ::accept4(acceptor.native_handle(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
            if (fd < 0) {
                if (errno == EINTR || errno == ECONNABORTED)
                    continue;
                return;  // EAGAIN, or out of descriptors: the rest wait in the backlog
            }
            if (conns.size() >= options.max_connections) {
                ::close(fd);
                ++c.refused_connections;
                continue;
            }
            auto challenge = random_challenge();
            if (!challenge) {
                ::close(fd);
                ++c.refused_connections;
                continue;
            }
            const int one = 1;
            ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            Connection k;
            k.fd = fd;
            k.challenge = *challenge;
            k.out = encode_hello(k.challenge);
            k.deadline_ns = now + options.idle_timeout_ns;
            recent[recent_next] = k.challenge;
            recent_next = (recent_next + 1) % kRecentChallenges;
            recent_count = std::min(recent_count + 1, kRecentChallenges);
            conns.push_back(std::move(k));
            ++c.connections;
            flush(conns.back(), now);
        }
    }

    // Sends what it can of `out`; progress restarts the idle timeout.
    void flush(Connection& k, int64_t now) {
        while (!k.closed && k.out_off < k.out.size()) {
            const ssize_t n = ::send(k.fd, k.out.data() + k.out_off, k.out.size() - k.out_off,
                                     MSG_NOSIGNAL | MSG_DONTWAIT);
            if (n < 0 && errno == EINTR)
                continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
                return;
            if (n <= 0) {
                close(k);  // the client went away
                return;
            }
            k.out_off += size_t(n);
            k.deadline_ns = now + options.idle_timeout_ns;
        }
        if (k.out_off == k.out.size()) {
            k.out.clear();
            k.out_off = 0;
        }
    }

    void receive(Connection& k) {
        while (!k.closed && k.in.size() < in_cap()) {
            const size_t room = std::min(scratch.size(), in_cap() - k.in.size());
            const ssize_t n = ::recv(k.fd, scratch.data(), room, MSG_DONTWAIT);
            if (n < 0 && errno == EINTR)
                continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
                return;
            if (n <= 0) {
                close(k);  // closed by the client (0) or reset
                return;
            }
            k.in.insert(k.in.end(), scratch.data(), scratch.data() + n);
        }
    }

    bool replay_of_earlier_connection(std::span<const uint8_t> body, const Challenge& own) const {
        for (size_t i = 0; i < recent_count; ++i)
            if (recent[i] != own && mac_matches(body, options.key, recent[i]))
                return true;
        return false;
    }

    // Handles the whole frames received, one at a time, while no reply is being sent.
    void process(Connection& k) {
        while (!k.closed && k.out.empty() && k.in.size() >= kPrefixBytes) {
            const uint32_t len = read_prefix(k.in);
            if (len > options.max_request_bytes) {
                count(Reject::oversized);  // the prefix alone condemns it
                close(k);
                return;
            }
            if (k.in.size() < kPrefixBytes + len)
                return;
            const std::span<const uint8_t> body(k.in.data() + kPrefixBytes, len);
            Reject why = Reject::malformed;
            auto req = decode_request(body, options.key, k.challenge, k.next_seq, &why);
            if (!req) {
                if (why == Reject::bad_mac && replay_of_earlier_connection(body, k.challenge))
                    why = Reject::replayed;
                count(why);
                close(k);
                return;
            }
            ++c.requests;
            const uint64_t seq = k.next_seq++;
            k.in.erase(k.in.begin(), k.in.begin() + std::ptrdiff_t(kPrefixBytes + len));
            Reply reply;
            try {
                reply = handler(*req);
            } catch (const std::exception& e) {
                reply = Reply{false,
                              "the box failed on '" + req->command + "': " + e.what(),
                              nlohmann::json::object(),
                              {}};
            } catch (...) {
                reply = Reply{false,
                              "the box failed on '" + req->command + "'",
                              nlohmann::json::object(),
                              {}};
            }
            auto frame = encode_reply(reply, options.key, k.challenge, seq);
            if (!frame) {
                Reply fallback{false,
                               "the box could not send its reply: " + frame.error().message,
                               nlohmann::json::object(),
                               {}};
                frame = encode_reply(fallback, options.key, k.challenge, seq);
            }
            if (!frame) {  // cannot happen: the fallback is small
                close(k);
                return;
            }
            k.out = std::move(*frame);
            k.out_off = 0;
            ++c.replies;
            // The handler may take seconds (a rest pose capture): the idle time counts from now.
            const int64_t now = now_ns();
            k.deadline_ns = now + options.idle_timeout_ns;
            flush(k, now);
        }
    }
};

ControlServer::ControlServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ControlServer::~ControlServer() {
    for (auto& k : impl_->conns)
        impl_->close(k);
    boost::system::error_code ec;
    impl_->acceptor.close(ec);
}

Result<std::unique_ptr<ControlServer>> ControlServer::open(const ControlServerOptions& options,
                                                           Handler handler) {
    const std::string at =
        "control server on " + options.listen_address + ":" + std::to_string(options.port);
    if (options.max_request_bytes < kMinBodyBytes || options.max_request_bytes > kMaxRequestBytes)
        return make_error(Errc::invalid_argument, at + ": max_request_bytes must be " +
                                                      std::to_string(kMinBodyBytes) + ".." +
                                                      std::to_string(kMaxRequestBytes));
    if (options.max_connections < 1 || options.idle_timeout_ns <= 0)
        return make_error(Errc::invalid_argument,
                          at + ": max_connections and idle_timeout_ns must be positive");
    if (options.key == Key{})
        return make_error(Errc::invalid_argument, at + ": no key (all zero)");
    if (!handler)
        return make_error(Errc::invalid_argument, at + ": no handler");
    if (auto probe = random_challenge(); !probe)
        return make_error(Errc::internal, at + ": " + probe.error().message);
    boost::system::error_code ec;
    const ip::address addr = ip::make_address(options.listen_address, ec);
    if (ec)
        return make_error(Errc::invalid_argument,
                          at + ": '" + options.listen_address + "' is not an IP address");
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    impl->handler = std::move(handler);
    auto& a = impl->acceptor;
    const ip::tcp::endpoint ep(addr, options.port);
    auto fail = [&](const char* what) {
        return make_error(
            ec == boost::asio::error::address_in_use ? Errc::unavailable : Errc::io_error,
            at + ": " + what + ": " + ec.message());
    };
    if (a.open(ep.protocol(), ec); ec)
        return fail("socket");
    // A restarted daemon binds again at once, whatever connections linger in TIME_WAIT.
    if (a.set_option(ip::tcp::acceptor::reuse_address(true), ec); ec)
        return fail("SO_REUSEADDR");
    if (a.bind(ep, ec); ec)
        return fail("bind");
    if (a.listen(16, ec); ec)
        return fail("listen");
    if (a.non_blocking(true, ec); ec)
        return fail("non-blocking mode");
    return std::unique_ptr<ControlServer>(new ControlServer(std::move(impl)));
}

uint16_t ControlServer::port() const {
    boost::system::error_code ec;
    const auto ep = impl_->acceptor.local_endpoint(ec);
    return ec ? 0 : ep.port();
}

Status ControlServer::poll(int64_t timeout_ns) {
    Impl& m = *impl_;
    int64_t now = now_ns();
    int64_t wait_ns = std::max<int64_t>(timeout_ns, 0);
    std::vector<pollfd> fds;
    fds.reserve(m.conns.size() + 1);
    fds.push_back(pollfd{m.acceptor.native_handle(), POLLIN, 0});
    for (const auto& k : m.conns) {
        short events = 0;
        if (k.in.size() < m.in_cap())
            events |= POLLIN;
        if (!k.out.empty())
            events |= POLLOUT;
        fds.push_back(pollfd{k.fd, events, 0});
        wait_ns = std::min(wait_ns, std::max<int64_t>(k.deadline_ns - now, 0));
    }
    const int timeout_ms = int(std::min<int64_t>((wait_ns + 999'999) / 1'000'000, 60'000));
    const int ready = ::poll(fds.data(), fds.size(), timeout_ms);
    if (ready < 0) {
        if (errno == EINTR)
            return {};
        return make_error(Errc::io_error,
                          std::string("control server: poll: ") + std::strerror(errno));
    }
    now = now_ns();
    const size_t polled = m.conns.size();
    for (size_t i = 0; i < polled; ++i) {
        Connection& k = m.conns[i];
        const short re = fds[i + 1].revents;
        if (re & POLLOUT)
            m.flush(k, now);
        if (re & (POLLIN | POLLHUP | POLLERR))
            m.receive(k);
        m.process(k);
        if (!k.closed && k.out.empty() && (re & (POLLHUP | POLLERR)) && !(re & POLLIN))
            m.close(k);
    }
    if (fds[0].revents & POLLIN)
        m.accept_all(now);
    // Idle timeouts, on a fresh clock (handlers may have taken a while). A connection whose
    // request arrived meanwhile is served instead.
    now = now_ns();
    for (auto& k : m.conns) {
        if (k.closed || now < k.deadline_ns)
            continue;
        m.receive(k);
        m.process(k);
        if (!k.closed && now_ns() >= k.deadline_ns) {
            ++m.c.timeouts;
            m.close(k);
        }
    }
    std::erase_if(m.conns, [](const Connection& k) { return k.closed; });
    m.c.open = m.conns.size();
    return {};
}

ControlCounters ControlServer::counters() const {
    const auto& a = impl_->c;
    ControlCounters k;
    k.connections = a.connections;
    k.refused_connections = a.refused_connections;
    k.requests = a.requests;
    k.replies = a.replies;
    k.oversized = a.oversized;
    k.bad_magic = a.bad_magic;
    k.bad_mac = a.bad_mac;
    k.replayed = a.replayed;
    k.malformed = a.malformed;
    k.unexpected_kind = a.unexpected_kind;
    k.timeouts = a.timeouts;
    return k;
}

size_t ControlServer::open_connections() const {
    return impl_->c.open;
}

}  // namespace skincap::net::control
