// SPDX-License-Identifier: Apache-2.0
// The fake NOTIFY_SOCKET against libsystemd's own sd_notify: what the daemon's tests will rely on.
#include <gtest/gtest.h>
#include <systemd/sd-daemon.h>

#include <cstdlib>
#include <string>

#include "fake_notify_socket.hpp"

namespace skincap::test {
namespace {

TEST(FakeNotifySocket, ReceivesReadyStatusAndWatchdog) {
    FakeNotifySocket sock;
    ASSERT_TRUE(sock.ok()) << sock.error();
    EXPECT_EQ(std::string(std::getenv("NOTIFY_SOCKET")), sock.path());

    // sd_notify returns > 0 once it has sent the datagram.
    ASSERT_GT(sd_notify(0, "READY=1\nSTATUS=capturing at 60 Hz"), 0);
    auto m = sock.wait_for("READY=1", 2000);
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(FakeNotifySocket::lines(*m),
              (std::vector<std::string>{"READY=1", "STATUS=capturing at 60 Hz"}));

    ASSERT_GT(sd_notify(0, "WATCHDOG=1"), 0);
    ASSERT_GT(sd_notifyf(0, "STATUS=%d pairs", 42), 0);
    EXPECT_TRUE(sock.wait_for("WATCHDOG=1", 2000).has_value());
    EXPECT_TRUE(sock.wait_for("STATUS=42 pairs", 2000).has_value());
    EXPECT_EQ(sock.messages().size(), 3u);
}

TEST(FakeNotifySocket, RestoresTheEnvironment) {
    unsetenv("NOTIFY_SOCKET");
    {
        FakeNotifySocket sock;
        ASSERT_TRUE(sock.ok()) << sock.error();
        EXPECT_NE(std::getenv("NOTIFY_SOCKET"), nullptr);
    }
    EXPECT_EQ(std::getenv("NOTIFY_SOCKET"), nullptr);
    // Without NOTIFY_SOCKET sd_notify sends nothing and says so (0), as outside systemd.
    EXPECT_EQ(sd_notify(0, "READY=1"), 0);
}

TEST(FakeNotifySocket, NothingReceivedTimesOut) {
    FakeNotifySocket sock;
    ASSERT_TRUE(sock.ok()) << sock.error();
    EXPECT_FALSE(sock.receive(0).has_value());
    EXPECT_FALSE(sock.wait_for("READY=1", 10).has_value());
}

TEST(FakeNotifySocket, WatchdogIntervalFromTheEnvironment) {
    // What systemd sets for WatchdogSec=5s; the daemon pings at half of it.
    setenv("WATCHDOG_USEC", "5000000", 1);
    setenv("WATCHDOG_PID", std::to_string(getpid()).c_str(), 1);
    uint64_t usec = 0;
    EXPECT_GT(sd_watchdog_enabled(0, &usec), 0);
    EXPECT_EQ(usec, 5'000'000u);
    unsetenv("WATCHDOG_USEC");
    unsetenv("WATCHDOG_PID");
    EXPECT_EQ(sd_watchdog_enabled(0, &usec), 0);
}

}  // namespace
}  // namespace skincap::test
