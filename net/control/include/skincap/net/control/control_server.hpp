// SPDX-License-Identifier: Apache-2.0
// The box's end of the control channel (docs/control-protocol.md): a TCP listener that greets
// each connection with a fresh challenge, authenticates every request (HMAC-SHA-256 over the
// challenge, seq = previous + 1), hands it to the owner's Handler and sends back the MAC'd reply.
// Any bad frame closes its connection without a reply and is counted by cause.
//
// No thread or timer inside: the owner (skincapd) calls poll() in its own loop; the Handler runs
// in poll()'s thread and must not throw (an exception it lets out becomes an ok=false reply).
// counters() may be read from any thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "skincap/core/base/result.hpp"
#include "skincap/net/control/control.hpp"

namespace skincap::net::control {

struct ControlServerOptions {
    std::string listen_address = "0.0.0.0";  // IPv4 or IPv6 literal
    uint16_t port = kDefaultPort;            // 0: an ephemeral port (tests), see port()
    Key key{};
    size_t max_request_bytes = kMaxRequestBytes;  // a request body's limit, at most 4096
    size_t max_connections = 4;                   // more are accepted and closed at once
    // A connection that completes no request and takes no reply bytes for this long is closed.
    int64_t idle_timeout_ns = 10'000'000'000;
};

struct ControlCounters {
    uint64_t connections = 0;          // accepted and greeted
    uint64_t refused_connections = 0;  // closed at once: max_connections were open
    uint64_t requests = 0;             // authenticated requests handed to the handler
    uint64_t replies = 0;              // replies queued
    // Frames refused (the connection closed without a reply), by cause (control::Reject).
    uint64_t oversized = 0, bad_magic = 0, bad_mac = 0, replayed = 0, malformed = 0,
             unexpected_kind = 0;
    uint64_t timeouts = 0;  // connections closed by the idle timeout
};

using Handler = std::function<Reply(const Request&)>;

class ControlServer {
  public:
    static Result<std::unique_ptr<ControlServer>> open(const ControlServerOptions& options,
                                                       Handler handler);
    ~ControlServer();
    ControlServer(const ControlServer&) = delete;
    ControlServer& operator=(const ControlServer&) = delete;

    uint16_t port() const;  // the bound port (the ephemeral one when options.port was 0)

    // Waits up to timeout_ns (0: not at all) for sockets to be ready, then accepts, reads,
    // handles, writes and times out what is due. Returns early on a signal (EINTR). Fails only
    // if the wait itself fails.
    Status poll(int64_t timeout_ns);

    ControlCounters counters() const;
    size_t open_connections() const;

  private:
    struct Impl;
    explicit ControlServer(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace skincap::net::control
