// SPDX-License-Identifier: Apache-2.0
// The workstation's end of the control channel (docs/control-protocol.md): connects, reads the
// box's hello (its challenge), then sends MAC'd requests with seq 1, 2, ... and checks that each
// reply is authentic (same key, same challenge) and answers that very request (same seq).
// Blocking with deadlines; no thread inside. After a failed call the connection is unusable.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "skincap/core/base/result.hpp"
#include "skincap/net/control/control.hpp"

namespace skincap::net::control {

class ControlClient {
  public:
    // host_port: "ADDR" or "ADDR:PORT" (default port 9871); ADDR an IP address ("[v6]:PORT" for
    // IPv6 with a port) or a host name. Errors: Errc::timeout (no connection or hello within
    // timeout_ns), Errc::unavailable (refused, or closed before the hello), Errc::parse_error.
    static Result<std::unique_ptr<ControlClient>> connect(const std::string& host_port,
                                                          const Key& key, int64_t timeout_ns);
    ~ControlClient();
    ControlClient(const ControlClient&) = delete;
    ControlClient& operator=(const ControlClient&) = delete;

    // Sends one request and waits up to timeout_ns for its reply. A reply with ok=false is a
    // value, not an error. Errors: Errc::timeout; Errc::unavailable when the box closed the
    // connection without a reply (wrong key, or the request was refused); Errc::parse_error
    // when the reply is not authentic or malformed.
    Result<Reply> call(const Request& request, int64_t timeout_ns);

    const std::string& box() const { return box_; }  // "ADDR:PORT", for messages

  private:
    ControlClient(int fd, std::string box, const Key& key, const Challenge& challenge);
    int fd_ = -1;
    std::string box_;
    Key key_{};
    Challenge challenge_{};
    uint64_t seq_ = 0;
    bool broken_ = false;
};

}  // namespace skincap::net::control
