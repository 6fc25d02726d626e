// SPDX-License-Identifier: Apache-2.0
// The control channel over real TCP on 127.0.0.1 (net/control_server.hpp, control_client.hpp):
// the owner polls the server from a thread, as skincapd's loop does. A raw socket plays the
// client where the test must see exactly what the server sends (nothing, after a bad frame), and
// fake boxes (a plain listener) play the server where the client's errors are tested.
// Waits are bounded (seconds); no assertion depends on the machine's speed.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "skincap/net/control/control_client.hpp"
#include "skincap/net/control/control_server.hpp"

namespace {

using namespace skincap::net::control;
using skincap::Errc;

constexpr int64_t kSecond = 1'000'000'000;

Key key_of(uint8_t seed) {
    Key k{};
    for (size_t i = 0; i < k.size(); ++i)
        k[i] = uint8_t(seed * 11 + i);
    return k;
}

bool wait_until(const std::function<bool()>& cond, int timeout_s = 10) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
        if (cond())
            return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return cond();
}

// A blocking socket to 127.0.0.1:port whose reads give up after 10 s.
int connect_raw(uint16_t port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    timeval tv{10, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
        ::close(fd);
        return -1;
    }
    return fd;
}

bool send_all(int fd, const std::vector<uint8_t>& bytes) {
    size_t off = 0;
    while (off < bytes.size()) {
        const ssize_t n = ::send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
        if (n <= 0)
            return false;
        off += size_t(n);
    }
    return true;
}

bool read_exact(int fd, uint8_t* p, size_t n) {
    size_t got = 0;
    while (got < n) {
        const ssize_t r = ::recv(fd, p + got, n - got, 0);
        if (r <= 0)
            return false;
        got += size_t(r);
    }
    return true;
}

// One frame's body; nullopt on EOF, reset or the 10 s read timeout.
std::optional<std::vector<uint8_t>> read_frame(int fd) {
    uint8_t prefix[4];
    if (!read_exact(fd, prefix, 4))
        return std::nullopt;
    std::vector<uint8_t> body(read_prefix(prefix));
    if (!read_exact(fd, body.data(), body.size()))
        return std::nullopt;
    return body;
}

// Reads until the server closes: the bytes it sent before (none expected). `closed` is false if
// the read timed out instead.
struct Drain {
    size_t bytes = 0;
    bool closed = false;
};
Drain drain(int fd) {
    Drain d;
    uint8_t buf[4096];
    for (;;) {
        const ssize_t r = ::recv(fd, buf, sizeof buf, 0);
        if (r > 0) {
            d.bytes += size_t(r);
            continue;
        }
        d.closed = r == 0 || errno == ECONNRESET;
        return d;
    }
}

Reply state_reply(const std::string& mode) {
    Reply r;
    r.body = {{"state", {{"mode", mode}, {"take", ""}, {"streaming", false}}}};
    return r;
}

// A ControlServer on 127.0.0.1, an ephemeral port, polled by an owner thread.
class ControlServerTest : public ::testing::Test {
  protected:
    void start(ControlServerOptions o = {}) {
        o.listen_address = "127.0.0.1";
        o.port = 0;
        o.key = key_;
        auto s = ControlServer::open(o, [this](const Request& r) { return handle(r); });
        ASSERT_TRUE(s) << s.error().message;
        server_ = std::move(*s);
        port_ = server_->port();
        ASSERT_NE(port_, 0);
        owner_ = std::thread([this] {
            while (!stop_) {
                auto st = server_->poll(20'000'000);
                if (!st)
                    poll_errors_++;
            }
        });
    }
    void TearDown() override {
        stop_ = true;
        if (owner_.joinable())
            owner_.join();
    }
    Reply handle(const Request& r) {
        ++handled_;
        if (r.command == "status")
            return state_reply("idle");
        if (r.command == "fetch") {
            Reply rep = state_reply("idle");
            rep.data.resize(size_t(r.args.value("length", 0)));
            for (size_t i = 0; i < rep.data.size(); ++i)
                rep.data[i] = uint8_t(i * 7 + 1);
            return rep;
        }
        if (r.command == "slow") {  // a handler that takes longer than the idle timeout
            std::this_thread::sleep_for(std::chrono::milliseconds(r.args.value("ms", 0)));
            return state_reply("idle");
        }
        if (r.command == "throw")
            throw std::runtime_error("handler bug");
        Reply no = state_reply("idle");
        no.ok = false;
        no.error = "unknown command '" + r.command + "'";
        return no;
    }
    ControlCounters counters() const { return server_->counters(); }
    std::string box() const { return "127.0.0.1:" + std::to_string(port_); }

    // A raw connection that has read its hello.
    int greeted(Challenge* challenge) {
        const int fd = connect_raw(port_);
        EXPECT_GE(fd, 0);
        auto hello = read_frame(fd);
        EXPECT_TRUE(hello);
        auto c = hello ? decode_hello(*hello) : decode_hello({});
        EXPECT_TRUE(c);
        if (c)
            *challenge = *c;
        return fd;
    }

    Key key_ = key_of(1);
    std::unique_ptr<ControlServer> server_;
    uint16_t port_ = 0;
    std::thread owner_;
    std::atomic<bool> stop_{false};
    std::atomic<int> handled_{0}, poll_errors_{0};
};

TEST_F(ControlServerTest, StatusRoundTrip) {
    start();
    auto client = ControlClient::connect(box(), key_, 5 * kSecond);
    ASSERT_TRUE(client) << client.error().message;
    for (int i = 0; i < 3; ++i) {
        auto r = (*client)->call({"status", {}}, 5 * kSecond);
        ASSERT_TRUE(r) << r.error().message;
        EXPECT_TRUE(r->ok);
        EXPECT_EQ(r->body["state"]["mode"], "idle");
    }
    auto refused = (*client)->call({"frobnicate", {}}, 5 * kSecond);
    ASSERT_TRUE(refused);  // a refusal is a reply
    EXPECT_FALSE(refused->ok);
    EXPECT_EQ(refused->error, "unknown command 'frobnicate'");
    const auto c = counters();
    EXPECT_EQ(c.connections, 1u);
    EXPECT_EQ(c.requests, 4u);
    EXPECT_EQ(c.replies, 4u);
    EXPECT_EQ(c.bad_mac + c.replayed + c.malformed + c.bad_magic + c.oversized, 0u);
    EXPECT_EQ(poll_errors_, 0);
}

TEST_F(ControlServerTest, MegabyteReplyAndHandlerException) {
    start();
    auto client = ControlClient::connect(box(), key_, 5 * kSecond);
    ASSERT_TRUE(client) << client.error().message;
    auto r = (*client)->call({"fetch", {{"length", kMaxReplyDataBytes}}}, 10 * kSecond);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_EQ(r->data.size(), kMaxReplyDataBytes);
    for (size_t i = 0; i < r->data.size(); i += 4099)
        ASSERT_EQ(r->data[i], uint8_t(i * 7 + 1));
    auto t = (*client)->call({"throw", {}}, 5 * kSecond);
    ASSERT_TRUE(t) << t.error().message;
    EXPECT_FALSE(t->ok);
    EXPECT_NE(t->error.find("handler bug"), std::string::npos);
    // The connection still serves.
    EXPECT_TRUE((*client)->call({"status", {}}, 5 * kSecond));
}

TEST_F(ControlServerTest, WrongKeyIsClosedWithoutReply) {
    start();
    auto client = ControlClient::connect(box(), key_of(2), 5 * kSecond);
    ASSERT_TRUE(client) << client.error().message;  // the hello is not authenticated
    auto r = (*client)->call({"status", {}}, 5 * kSecond);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, Errc::unavailable);
    EXPECT_NE(r.error().message.find("the box closed the connection without a reply (wrong key, "
                                     "or the request was refused)"),
              std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find(box()), std::string::npos);
    EXPECT_TRUE(wait_until([&] { return counters().bad_mac == 1; }));

    // On the wire: the server sends nothing back, it just closes.
    Challenge ch{};
    const int fd = greeted(&ch);
    auto frame = encode_request({"status", {}}, key_of(3), ch, 1);
    ASSERT_TRUE(frame);
    ASSERT_TRUE(send_all(fd, *frame));
    const Drain d = drain(fd);
    ::close(fd);
    EXPECT_TRUE(d.closed);
    EXPECT_EQ(d.bytes, 0u);
    EXPECT_TRUE(wait_until([&] { return counters().bad_mac == 2; }));
    EXPECT_EQ(counters().replies, 0u);
    EXPECT_EQ(handled_, 0);
}

TEST_F(ControlServerTest, ReplayedRequestOnSameAndNewConnection) {
    start();
    Challenge ch{};
    const int a = greeted(&ch);
    auto frame = encode_request({"status", {}}, key_, ch, 1);
    ASSERT_TRUE(frame);
    ASSERT_TRUE(send_all(a, *frame));
    auto reply = read_frame(a);
    ASSERT_TRUE(reply);
    auto decoded = decode_reply(*reply, key_, ch, 1);
    ASSERT_TRUE(decoded) << decoded.error().message;
    EXPECT_TRUE(decoded->ok);

    // The captured frame again, on the same connection: old seq.
    ASSERT_TRUE(send_all(a, *frame));
    Drain d = drain(a);
    ::close(a);
    EXPECT_TRUE(d.closed);
    EXPECT_EQ(d.bytes, 0u);
    EXPECT_TRUE(wait_until([&] { return counters().replayed == 1; }));

    // On a new connection: another challenge. Told from a wrong key by the server's memory of
    // recent challenges.
    Challenge ch2{};
    const int b = greeted(&ch2);
    EXPECT_NE(ch2, ch);
    ASSERT_TRUE(send_all(b, *frame));
    d = drain(b);
    ::close(b);
    EXPECT_TRUE(d.closed);
    EXPECT_EQ(d.bytes, 0u);
    EXPECT_TRUE(wait_until([&] { return counters().replayed == 2; }));
    EXPECT_EQ(counters().bad_mac, 0u);
    EXPECT_EQ(counters().replies, 1u);
    EXPECT_EQ(handled_, 1);
}

TEST_F(ControlServerTest, BadFramesAreCountedAndClosed) {
    start();
    struct Case {
        const char* name;
        std::function<std::vector<uint8_t>(const Challenge&)> bytes;
        std::function<uint64_t(const ControlCounters&)> counter;
    };
    const std::vector<Case> cases = {
        {"garbage",
         [](const Challenge&) {
             std::vector<uint8_t> g = {96, 0, 0, 0};
             g.resize(100, 0x5A);
             return g;
         },
         [](const ControlCounters& c) { return c.bad_magic; }},
        {"oversized length alone",  // the body never comes: the prefix condemns it
         [](const Challenge&) {
             return std::vector<uint8_t>{0x01, 0x10, 0, 0};
         },
         [](const ControlCounters& c) { return c.oversized; }},
        {"huge length",
         [](const Challenge&) {
             return std::vector<uint8_t>{0xff, 0xff, 0xff, 0xff};
         },
         [](const ControlCounters& c) { return c.oversized; }},
        {"truncated framing",
         [](const Challenge&) {
             return std::vector<uint8_t>{10, 0, 0, 0, 'S', 'K', 'C', '1', 2, 0, 0, 0, 0, 0};
         },
         [](const ControlCounters& c) { return c.malformed; }},
        {"empty body",
         [](const Challenge&) {
             return std::vector<uint8_t>{0, 0, 0, 0};
         },
         [](const ControlCounters& c) { return c.malformed; }},
        {"a reply sent to the box",
         [this](const Challenge& ch) { return *encode_reply(Reply{}, key_, ch, 1); },
         [](const ControlCounters& c) { return c.unexpected_kind; }},
        {"a hello sent to the box", [](const Challenge& ch) { return encode_hello(ch); },
         // Not MAC'd: as a request, its (zero) MAC fails first.
         [](const ControlCounters& c) { return c.bad_mac; }},
    };
    for (const auto& k : cases) {
        SCOPED_TRACE(k.name);
        const uint64_t before = k.counter(counters());
        Challenge ch{};
        const int fd = greeted(&ch);
        ASSERT_TRUE(send_all(fd, k.bytes(ch)));
        const Drain d = drain(fd);
        ::close(fd);
        EXPECT_TRUE(d.closed);
        EXPECT_EQ(d.bytes, 0u);
        EXPECT_TRUE(wait_until([&] { return k.counter(counters()) == before + 1; }));
    }
    EXPECT_EQ(counters().replies, 0u);
    EXPECT_EQ(handled_, 0);
    // The server still serves.
    auto client = ControlClient::connect(box(), key_, 5 * kSecond);
    ASSERT_TRUE(client);
    EXPECT_TRUE((*client)->call({"status", {}}, 5 * kSecond));
}

TEST_F(ControlServerTest, TooManyConnectionsAreRefused) {
    ControlServerOptions o;
    o.max_connections = 2;
    start(o);
    Challenge ch{};
    const int a = greeted(&ch);
    const int b = greeted(&ch);
    const int c = connect_raw(port_);  // the kernel accepts; the server closes it at once
    ASSERT_GE(c, 0);
    const Drain d = drain(c);
    ::close(c);
    EXPECT_TRUE(d.closed);
    EXPECT_EQ(d.bytes, 0u);  // not even a hello
    EXPECT_TRUE(wait_until([&] { return counters().refused_connections == 1; }));
    auto client = ControlClient::connect(box(), key_, 5 * kSecond);
    ASSERT_FALSE(client);
    EXPECT_EQ(client.error().code, Errc::unavailable);
    EXPECT_NE(client.error().message.find("before greeting"), std::string::npos)
        << client.error().message;
    // A slot freed is a slot again.
    ::close(a);
    EXPECT_TRUE(wait_until([&] { return server_->open_connections() == 1; }));
    client = ControlClient::connect(box(), key_, 5 * kSecond);
    ASSERT_TRUE(client) << client.error().message;
    EXPECT_TRUE((*client)->call({"status", {}}, 5 * kSecond));
    ::close(b);
}

TEST_F(ControlServerTest, IdleConnectionsTimeOut) {
    ControlServerOptions o;
    o.idle_timeout_ns = 200'000'000;
    start(o);
    Challenge ch{};
    const int fd = greeted(&ch);
    // Half a request, then silence: partial frames do not keep a connection alive.
    ASSERT_TRUE(send_all(fd, {60, 0, 0, 0, 'S', 'K'}));
    const Drain d = drain(fd);  // bounded by the socket's 10 s read timeout
    ::close(fd);
    EXPECT_TRUE(d.closed);
    EXPECT_EQ(d.bytes, 0u);
    EXPECT_TRUE(wait_until([&] { return counters().timeouts == 1; }));
    EXPECT_TRUE(wait_until([&] { return server_->open_connections() == 0; }));
}

TEST_F(ControlServerTest, SlowHandlerDoesNotTimeOutItsConnection) {
    ControlServerOptions o;
    o.idle_timeout_ns = kSecond;
    start(o);
    auto client = ControlClient::connect(box(), key_, 5 * kSecond);
    ASSERT_TRUE(client) << client.error().message;
    auto r = (*client)->call({"slow", {{"ms", 1200}}}, 10 * kSecond);
    ASSERT_TRUE(r) << r.error().message;
    // The idle time counts from the reply, not from the request.
    r = (*client)->call({"status", {}}, 5 * kSecond);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(counters().timeouts, 0u);
}

TEST(ControlServerOpen, RefusesBadOptions) {
    ControlServerOptions o;
    o.listen_address = "127.0.0.1";
    o.port = 0;
    auto handler = [](const Request&) { return Reply{}; };
    auto no_key = ControlServer::open(o, handler);
    ASSERT_FALSE(no_key);
    EXPECT_NE(no_key.error().message.find("no key"), std::string::npos);
    o.key = key_of(1);
    o.max_request_bytes = kMaxRequestBytes + 1;
    EXPECT_FALSE(ControlServer::open(o, handler));
    o.max_request_bytes = kMaxRequestBytes;
    o.listen_address = "not-an-address";
    EXPECT_FALSE(ControlServer::open(o, handler));
    // A port in use is named.
    o.listen_address = "127.0.0.1";
    auto first = ControlServer::open(o, handler);
    ASSERT_TRUE(first);
    o.port = (*first)->port();
    auto second = ControlServer::open(o, handler);
    ASSERT_FALSE(second);
    EXPECT_EQ(second.error().code, Errc::unavailable);
    EXPECT_NE(second.error().message.find(std::to_string(o.port)), std::string::npos);
}

// A plain TCP listener on 127.0.0.1 whose one connection `script` plays the box.
class FakeBox {
  public:
    explicit FakeBox(std::function<void(int fd)> script) {
        fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
        ::listen(fd_, 4);
        socklen_t len = sizeof a;
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
        port_ = ntohs(a.sin_port);
        thread_ = std::thread([this, script] {
            const int c = ::accept(fd_, nullptr, nullptr);
            if (c < 0)
                return;
            timeval tv{10, 0};
            ::setsockopt(c, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
            script(c);
            // Holds the connection until the client is done with it.
            uint8_t b[256];
            while (::recv(c, b, sizeof b, 0) > 0) {
            }
            ::close(c);
        });
    }
    ~FakeBox() {
        ::shutdown(fd_, SHUT_RDWR);
        if (thread_.joinable())
            thread_.join();
        ::close(fd_);
    }
    std::string box() const { return "127.0.0.1:" + std::to_string(port_); }

  private:
    int fd_ = -1;
    uint16_t port_ = 0;
    std::thread thread_;
};

TEST(ControlClientErrors, NoServerIsRefused) {
    // A port nobody listens on: bound, then closed.
    const int s = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
    const std::string box = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
    ::close(s);
    auto c = ControlClient::connect(box, key_of(1), 5 * kSecond);
    ASSERT_FALSE(c);
    EXPECT_EQ(c.error().code, Errc::unavailable);
    EXPECT_NE(c.error().message.find(box), std::string::npos);
    EXPECT_NE(c.error().message.find("refused"), std::string::npos) << c.error().message;
}

TEST(ControlClientErrors, BadBoxAddresses) {
    for (const char* bad :
         {"", ":9871", "127.0.0.1:", "127.0.0.1:0", "127.0.0.1:70000", "127.0.0.1:x", "[::1"}) {
        auto c = ControlClient::connect(bad, key_of(1), kSecond);
        ASSERT_FALSE(c) << bad;
        EXPECT_EQ(c.error().code, Errc::invalid_argument) << bad;
    }
}

TEST(ControlClientErrors, NoHelloTimesOut) {
    FakeBox fake([](int) {});  // accepts, says nothing
    auto c = ControlClient::connect(fake.box(), key_of(1), kSecond / 5);
    ASSERT_FALSE(c);
    EXPECT_EQ(c.error().code, Errc::timeout);
    EXPECT_NE(c.error().message.find(fake.box()), std::string::npos);
}

TEST(ControlClientErrors, NoReplyTimesOut) {
    FakeBox fake([](int fd) { send_all(fd, encode_hello(Challenge{})); });
    auto c = ControlClient::connect(fake.box(), key_of(1), 5 * kSecond);
    ASSERT_TRUE(c) << c.error().message;
    auto r = (*c)->call({"status", {}}, kSecond / 5);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, Errc::timeout);
    EXPECT_NE(r.error().message.find(fake.box()), std::string::npos);
    // The connection is not used again after a failure.
    auto again = (*c)->call({"status", {}}, kSecond / 5);
    ASSERT_FALSE(again);
    EXPECT_EQ(again.error().code, Errc::unavailable);
}

TEST(ControlClientErrors, ForgedOrStaleRepliesAreRefused) {
    struct Case {
        const char* name;
        Key reply_key;
        uint64_t seq_delta;
        bool other_challenge;
    };
    for (const Case& k :
         {Case{"other key", key_of(9), 0, false}, Case{"old seq", key_of(1), 1, false},
          Case{"other connection", key_of(1), 0, true}}) {
        SCOPED_TRACE(k.name);
        FakeBox fake([&k](int fd) {
            Challenge ch{};
            ch[0] = 1;
            send_all(fd, encode_hello(ch));
            auto req = read_frame(fd);
            if (!req)
                return;
            Challenge mac_ch = ch;
            if (k.other_challenge)
                mac_ch[0] = 2;
            Reply r;
            send_all(fd, *encode_reply(r, k.reply_key, mac_ch, 1 - k.seq_delta));
        });
        auto c = ControlClient::connect(fake.box(), key_of(1), 5 * kSecond);
        ASSERT_TRUE(c) << c.error().message;
        auto r = (*c)->call({"status", {}}, 5 * kSecond);
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error().code, Errc::parse_error);
        EXPECT_NE(r.error().message.find(fake.box()), std::string::npos);
    }
}

}  // namespace
