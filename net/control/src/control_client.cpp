// SPDX-License-Identifier: Apache-2.0
// The control channel's client (control_client.hpp): blocking calls on a non-blocking socket,
// every wait bounded by poll() against the call's deadline.
#include "skincap/net/control/control_client.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <netinet/in.h>
#include <netinet/tcp.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

namespace skincap::net::control {

namespace ip = boost::asio::ip;

namespace {

constexpr const char* kClosedWithoutReply =
    "the box closed the connection without a reply (wrong key, or the request was refused)";

int64_t now_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

std::string seconds(int64_t ns) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f s", double(ns) / 1e9);
    return b;
}

// Waits until fd is ready for `events` or the deadline passes: 1 ready, 0 timeout, -1 error.
int wait_fd(int fd, short events, int64_t deadline_ns) {
    for (;;) {
        const int64_t left = deadline_ns - now_ns();
        if (left <= 0)
            return 0;
        pollfd p{fd, events, 0};
        const int ms = int(std::min<int64_t>((left + 999'999) / 1'000'000, 60'000));
        const int r = ::poll(&p, 1, ms);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0)
            return -1;
        if (r > 0)
            return 1;
    }
}

enum class Io { ok, closed, timeout, error };

// Reads exactly n bytes; `closed` if the peer closed (or reset) the connection first.
Io read_exact(int fd, uint8_t* buf, size_t n, int64_t deadline_ns, int* err) {
    size_t got = 0;
    while (got < n) {
        const ssize_t r = ::recv(fd, buf + got, n - got, MSG_DONTWAIT);
        if (r > 0) {
            got += size_t(r);
            continue;
        }
        if (r == 0)
            return Io::closed;
        if (errno == EINTR)
            continue;
        if (errno == ECONNRESET || errno == EPIPE)
            return Io::closed;
        if (errno != EAGAIN && errno != EWOULDBLOCK) {
            *err = errno;
            return Io::error;
        }
        const int w = wait_fd(fd, POLLIN, deadline_ns);
        if (w == 0)
            return Io::timeout;
        if (w < 0) {
            *err = errno;
            return Io::error;
        }
    }
    return Io::ok;
}

Io write_all(int fd, const uint8_t* buf, size_t n, int64_t deadline_ns, int* err) {
    size_t sent = 0;
    while (sent < n) {
        const ssize_t r = ::send(fd, buf + sent, n - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (r > 0) {
            sent += size_t(r);
            continue;
        }
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0 && (errno == ECONNRESET || errno == EPIPE))
            return Io::closed;
        if (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
            *err = errno;
            return Io::error;
        }
        const int w = wait_fd(fd, POLLOUT, deadline_ns);
        if (w == 0)
            return Io::timeout;
        if (w < 0) {
            *err = errno;
            return Io::error;
        }
    }
    return Io::ok;
}

// "ADDR", "ADDR:PORT", "[V6]", "[V6]:PORT" or a bare IPv6 address.
Result<std::pair<std::string, uint16_t>> split_host_port(const std::string& text) {
    std::string host = text;
    std::string port_text;
    if (!text.empty() && text.front() == '[') {
        const size_t close = text.find(']');
        if (close == std::string::npos)
            return make_error(Errc::invalid_argument, "box '" + text + "': no ']' after '['");
        host = text.substr(1, close - 1);
        if (close + 1 < text.size()) {
            if (text[close + 1] != ':')
                return make_error(Errc::invalid_argument, "box '" + text + "': expected :PORT");
            port_text = text.substr(close + 2);
        }
    } else if (std::count(text.begin(), text.end(), ':') == 1) {
        const size_t colon = text.find(':');
        host = text.substr(0, colon);
        port_text = text.substr(colon + 1);
    }
    if (host.empty())
        return make_error(Errc::invalid_argument, "box '" + text + "': no address");
    unsigned port = kDefaultPort;
    if (!port_text.empty() || text.back() == ':') {
        const auto [end, ec] =
            std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
        if (ec != std::errc() || end != port_text.data() + port_text.size() || port == 0 ||
            port > 65535)
            return make_error(Errc::invalid_argument,
                              "box '" + text + "': port '" + port_text + "' is not 1..65535");
    }
    return std::pair<std::string, uint16_t>(host, uint16_t(port));
}

}  // namespace

ControlClient::ControlClient(int fd, std::string box, const Key& key, const Challenge& challenge)
    : fd_(fd), box_(std::move(box)), key_(key), challenge_(challenge) {}

ControlClient::~ControlClient() {
    if (fd_ >= 0)
        ::close(fd_);
}

Result<std::unique_ptr<ControlClient>> ControlClient::connect(const std::string& host_port,
                                                              const Key& key, int64_t timeout_ns) {
    auto hp = split_host_port(host_port);
    if (!hp)
        return hp.error();
    const auto& [host, port] = *hp;
    const bool v6 = host.find(':') != std::string::npos;
    const std::string box = (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
    const int64_t deadline = now_ns() + timeout_ns;

    boost::asio::io_context io;
    ip::tcp::resolver resolver(io);
    boost::system::error_code ec;
    const auto endpoints = resolver.resolve(host, std::to_string(port), ec);
    if (ec || endpoints.empty())
        return make_error(Errc::not_found,
                          "box " + box + ": cannot resolve '" + host + "': " + ec.message());

    Error last = make_error(Errc::unavailable, "box " + box + ": no address to connect to");
    for (const auto& entry : endpoints) {
        const ip::tcp::endpoint ep = entry.endpoint();
        const int fd =
            ::socket(ep.protocol().family(), SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
        if (fd < 0) {
            last = make_error(Errc::io_error, "box " + box + ": socket: " + std::strerror(errno));
            continue;
        }
        auto give_up = [&](Errc code, const std::string& msg) {
            ::close(fd);
            last = make_error(code, "box " + box + ": " + msg);
        };
        int rc = ::connect(fd, ep.data(), socklen_t(ep.size()));
        if (rc != 0 && errno != EINPROGRESS) {
            give_up(Errc::unavailable, std::string("cannot connect: ") + std::strerror(errno));
            continue;
        }
        if (rc != 0) {
            const int w = wait_fd(fd, POLLOUT, deadline);
            if (w == 0) {
                give_up(Errc::timeout, "no connection within " + seconds(timeout_ns));
                continue;
            }
            int soerr = 0;
            socklen_t len = sizeof soerr;
            if (w < 0 || ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &soerr, &len) != 0 || soerr != 0) {
                give_up(Errc::unavailable,
                        std::string("cannot connect: ") + std::strerror(soerr ? soerr : errno));
                continue;
            }
        }
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);

        // The hello: the challenge every MAC of this connection covers.
        uint8_t prefix[kPrefixBytes];
        int err = 0;
        Io io_rc = read_exact(fd, prefix, sizeof prefix, deadline, &err);
        std::vector<uint8_t> body;
        if (io_rc == Io::ok) {
            const uint32_t len = read_prefix(prefix);
            if (len > kMaxRequestBytes) {
                give_up(Errc::parse_error, "its greeting is " + std::to_string(len) +
                                               " bytes long: not a skincap box's control port?");
                continue;
            }
            body.resize(len);
            io_rc = read_exact(fd, body.data(), body.size(), deadline, &err);
        }
        if (io_rc == Io::timeout) {
            give_up(Errc::timeout, "no greeting within " + seconds(timeout_ns));
            continue;
        }
        if (io_rc == Io::closed) {
            give_up(Errc::unavailable,
                    "the box closed the connection before greeting (it serves a few control "
                    "connections at a time: another client?)");
            continue;
        }
        if (io_rc == Io::error) {
            give_up(Errc::io_error, std::string("reading its greeting: ") + std::strerror(err));
            continue;
        }
        auto challenge = decode_hello(body);
        if (!challenge) {
            give_up(challenge.error().code, challenge.error().message);
            continue;
        }
        return std::unique_ptr<ControlClient>(new ControlClient(fd, box, key, *challenge));
    }
    return last;
}

Result<Reply> ControlClient::call(const Request& request, int64_t timeout_ns) {
    if (broken_)
        return make_error(Errc::unavailable,
                          "box " + box_ + ": the connection failed earlier; connect again");
    auto frame = encode_request(request, key_, challenge_, seq_ + 1);
    if (!frame)
        return frame.error();
    ++seq_;
    broken_ = true;  // until this call succeeds
    const int64_t deadline = now_ns() + timeout_ns;
    const std::string at = "box " + box_ + ": " + request.command + ": ";
    auto io_error = [&](Io r, int err) {
        if (r == Io::timeout)
            return make_error(Errc::timeout, at + "no reply within " + seconds(timeout_ns));
        if (r == Io::closed)
            return make_error(Errc::unavailable, at + kClosedWithoutReply);
        return make_error(Errc::io_error, at + std::strerror(err));
    };
    int err = 0;
    if (Io r = write_all(fd_, frame->data(), frame->size(), deadline, &err); r != Io::ok)
        return io_error(r, err);
    uint8_t prefix[kPrefixBytes];
    if (Io r = read_exact(fd_, prefix, sizeof prefix, deadline, &err); r != Io::ok)
        return io_error(r, err);
    const uint32_t len = read_prefix(prefix);
    if (len > kMaxReplyBytes)
        return make_error(Errc::parse_error, at + "reply of " + std::to_string(len) +
                                                 " bytes, more than a reply may be");
    std::vector<uint8_t> body(len);
    if (Io r = read_exact(fd_, body.data(), body.size(), deadline, &err); r != Io::ok) {
        if (r == Io::closed)
            return make_error(Errc::unavailable,
                              at + "the box closed the connection in the middle of its reply");
        return io_error(r, err);
    }
    auto reply = decode_reply(body, key_, challenge_, seq_);
    if (!reply)
        return make_error(Errc::parse_error, at + reply.error().message);
    broken_ = false;
    return reply;
}

}  // namespace skincap::net::control
