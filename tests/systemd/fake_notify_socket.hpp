// SPDX-License-Identifier: Apache-2.0
// A stand-in for systemd's notification socket, for tests of sd_notify users (PID 1 is not systemd
// on the build machines): binds an AF_UNIX datagram socket at a fresh path, points NOTIFY_SOCKET at
// it for its lifetime, and collects the datagrams ("READY=1\nSTATUS=...") sent to it.
//   FakeNotifySocket sock;                 // NOTIFY_SOCKET set
//   run_daemon_step();                     // calls sd_notify(...)
//   auto m = sock.wait_for("READY=1", 1000);
// Header-only, no gtest: usable from any test. Not thread-safe; one per test.
#pragma once

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

namespace skincap::test {

class FakeNotifySocket {
  public:
    // set_env false: the caller passes path() to the code under test itself.
    explicit FakeNotifySocket(bool set_env = true) {
        char dir[] = "/tmp/skincap-notify-XXXXXX";
        if (mkdtemp(dir) == nullptr) {
            error_ = std::string("mkdtemp: ") + std::strerror(errno);
            return;
        }
        dir_ = dir;
        path_ = dir_ + "/notify";
        fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        if (fd_ < 0 || path_.size() >= sizeof(addr.sun_path)) {
            error_ = std::string("socket: ") + std::strerror(errno);
            return;
        }
        std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
        if (bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
            error_ = "bind " + path_ + ": " + std::strerror(errno);
            return;
        }
        if (set_env) {
            const char* old = std::getenv("NOTIFY_SOCKET");
            old_env_ = old != nullptr ? std::optional<std::string>(old) : std::nullopt;
            setenv("NOTIFY_SOCKET", path_.c_str(), 1);
            env_set_ = true;
        }
    }
    ~FakeNotifySocket() {
        if (env_set_) {
            if (old_env_) {
                setenv("NOTIFY_SOCKET", old_env_->c_str(), 1);
            } else {
                unsetenv("NOTIFY_SOCKET");
            }
        }
        if (fd_ >= 0) {
            close(fd_);
        }
        if (!path_.empty()) {
            unlink(path_.c_str());
        }
        if (!dir_.empty()) {
            rmdir(dir_.c_str());
        }
    }
    FakeNotifySocket(const FakeNotifySocket&) = delete;
    FakeNotifySocket& operator=(const FakeNotifySocket&) = delete;

    bool ok() const { return error_.empty(); }
    const std::string& error() const { return error_; }
    const std::string& path() const { return path_; }

    // The next datagram, waiting up to timeout_ms; none if nothing came.
    std::optional<std::string> receive(int timeout_ms) {
        pollfd p{fd_, POLLIN, 0};
        if (fd_ < 0 || poll(&p, 1, timeout_ms) <= 0) {
            return std::nullopt;
        }
        std::string buf(4096, '\0');  // sd_notify messages are short; systemd takes up to 4 KiB
        const ssize_t n = recv(fd_, buf.data(), buf.size(), MSG_DONTWAIT);
        if (n < 0) {
            return std::nullopt;
        }
        buf.resize(static_cast<size_t>(n));
        messages_.push_back(buf);
        return buf;
    }

    // Receives until a datagram has a line equal to `line` (e.g. "READY=1"), waiting up to
    // timeout_ms in all; returns that datagram.
    std::optional<std::string> wait_for(const std::string& line, int timeout_ms) {
        const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
        for (;;) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                                  end - std::chrono::steady_clock::now())
                                  .count();
            auto m = receive(static_cast<int>(left > 0 ? left : 0));
            if (!m) {
                return std::nullopt;
            }
            for (const auto& l : lines(*m)) {
                if (l == line) {
                    return m;
                }
            }
        }
    }

    // Every datagram received so far, oldest first.
    const std::vector<std::string>& messages() const { return messages_; }

    // "A=1\nB=2" -> {"A=1", "B=2"}
    static std::vector<std::string> lines(const std::string& msg) {
        std::vector<std::string> out;
        size_t start = 0;
        while (start <= msg.size()) {
            const size_t nl = msg.find('\n', start);
            const std::string l = msg.substr(start, nl == std::string::npos ? nl : nl - start);
            if (!l.empty()) {
                out.push_back(l);
            }
            if (nl == std::string::npos) {
                break;
            }
            start = nl + 1;
        }
        return out;
    }

  private:
    std::string dir_, path_, error_;
    int fd_ = -1;
    bool env_set_ = false;
    std::optional<std::string> old_env_;
    std::vector<std::string> messages_;
};

}  // namespace skincap::test
