// SPDX-License-Identifier: Apache-2.0
// The control channel's codec (net/control.hpp, docs/control-protocol.md): round trips, every
// Reject cause, a flipped bit anywhere failing the MAC, replays by seq and by challenge, sizes,
// and the key file's errors (missing, malformed, too open, overwrite).
#include <stdlib.h>  // mkdtemp
#include <sys/stat.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <sodium.h>

#include "skincap/net/control/control.hpp"

namespace {

namespace fs = std::filesystem;
using namespace skincap::net::control;
using skincap::Errc;

Key test_key(uint8_t seed) {
    Key k{};
    for (size_t i = 0; i < k.size(); ++i)
        k[i] = uint8_t(seed + 7 * i);
    return k;
}

Challenge test_challenge(uint8_t seed) {
    Challenge c{};
    for (size_t i = 0; i < c.size(); ++i)
        c[i] = uint8_t(seed * 3 + i);
    return c;
}

// The body of a frame (what follows the length prefix).
std::vector<uint8_t> body_of(const std::vector<uint8_t>& frame) {
    EXPECT_GE(frame.size(), kPrefixBytes);
    EXPECT_EQ(read_prefix(frame), frame.size() - kPrefixBytes);
    return {frame.begin() + kPrefixBytes, frame.end()};
}

std::vector<uint8_t> request_body(const Request& r, const Key& k, const Challenge& c,
                                  uint64_t seq) {
    auto f = encode_request(r, k, c, seq);
    EXPECT_TRUE(f) << (f ? "" : f.error().message);
    return f ? body_of(*f) : std::vector<uint8_t>{};
}

Reject reject_of(const std::vector<uint8_t>& body, const Key& k, const Challenge& c, uint64_t seq) {
    Reject why = Reject::oversized;
    auto r = decode_request(body, k, c, seq, &why);
    EXPECT_FALSE(r);
    return why;
}

// HMAC-SHA-256 by libsodium directly over challenge || body-before-MAC, into the body's last 32
// bytes: forged frames carry a right MAC, so the checks behind the MAC are reached.
void put_mac(std::vector<uint8_t>& body, const Key& k, const Challenge& c) {
    crypto_auth_hmacsha256_state st;
    crypto_auth_hmacsha256_init(&st, k.data(), k.size());
    crypto_auth_hmacsha256_update(&st, c.data(), c.size());
    crypto_auth_hmacsha256_update(&st, body.data(), body.size() - kMacBytes);
    crypto_auth_hmacsha256_final(&st, body.data() + body.size() - kMacBytes);
}

// A body with arbitrary header fields and JSON, MAC'd right.
std::vector<uint8_t> forged(uint8_t kind, uint8_t reserved, uint64_t seq, const std::string& json,
                            const std::vector<uint8_t>& data, const Key& k, const Challenge& c) {
    std::vector<uint8_t> b = {'S', 'K', 'C', '1', kind, reserved};
    b.push_back(uint8_t(json.size()));
    b.push_back(uint8_t(json.size() >> 8));
    for (int i = 0; i < 4; ++i)
        b.push_back(uint8_t(data.size() >> (8 * i)));
    for (int i = 0; i < 8; ++i)
        b.push_back(uint8_t(seq >> (8 * i)));
    b.insert(b.end(), json.begin(), json.end());
    b.insert(b.end(), data.begin(), data.end());
    b.resize(b.size() + kMacBytes);
    put_mac(b, k, c);
    return b;
}

TEST(ControlCodec, RequestRoundTrip) {
    const Key k = test_key(1);
    const Challenge c = test_challenge(1);
    Request r{"start", {{"name", "arm_01"}, {"record", true}, {"stream", false}}};
    const auto body = request_body(r, k, c, 1);
    // Layout: magic, kind 2, reserved 0, json_len, data_len 0, seq 1.
    ASSERT_GE(body.size(), kMinBodyBytes);
    EXPECT_EQ(std::string(body.begin(), body.begin() + 4), "SKC1");
    EXPECT_EQ(body[4], 2);
    EXPECT_EQ(body[5], 0);
    EXPECT_EQ(size_t(body[6] | body[7] << 8), body.size() - kMinBodyBytes);
    EXPECT_EQ(body[8] | body[9] | body[10] | body[11], 0);
    EXPECT_EQ(body[12], 1);
    Reject why{};
    auto back = decode_request(body, k, c, 1, &why);
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_EQ(back->command, "start");
    EXPECT_EQ(back->args, r.args);
    // Default args: an empty object.
    auto plain = decode_request(request_body({"status", {}}, k, c, 7), k, c, 7);
    ASSERT_TRUE(plain);
    EXPECT_TRUE(plain->args.is_object());
    EXPECT_TRUE(plain->args.empty());
}

TEST(ControlCodec, ReplyRoundTripWithData) {
    const Key k = test_key(2);
    const Challenge c = test_challenge(2);
    Reply r;
    r.ok = false;
    r.error = "already recording take 'x'";
    r.body = {{"state", {{"mode", "recording"}}}};
    r.data.resize(kMaxReplyDataBytes);
    for (size_t i = 0; i < r.data.size(); ++i)
        r.data[i] = uint8_t(i * 31);
    auto f = encode_reply(r, k, c, 42);
    ASSERT_TRUE(f);
    const auto body = body_of(*f);
    EXPECT_EQ(body[4], 3);
    auto back = decode_reply(body, k, c, 42);
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_FALSE(back->ok);
    EXPECT_EQ(back->error, r.error);
    EXPECT_EQ(back->body, r.body);
    EXPECT_EQ(back->data, r.data);
    // Other seq, other challenge, other key: refused.
    Reject why{};
    EXPECT_FALSE(decode_reply(body, k, c, 41, &why));
    EXPECT_EQ(why, Reject::replayed);
    EXPECT_FALSE(decode_reply(body, k, test_challenge(3), 42, &why));
    EXPECT_EQ(why, Reject::bad_mac);
    EXPECT_FALSE(decode_reply(body, test_key(3), c, 42, &why));
    EXPECT_EQ(why, Reject::bad_mac);
    // More than 1 MiB of data is not encoded.
    r.data.push_back(0);
    EXPECT_FALSE(encode_reply(r, k, c, 1));
}

TEST(ControlCodec, ReplyWithInvalidUtf8IsEncodedNotThrown) {
    const Key k = test_key(2);
    const Challenge c = test_challenge(2);
    Reply r;
    r.body = {{"files", {{{"path", std::string("bad\xff\xfe")}}}}};
    auto f = encode_reply(r, k, c, 1);
    ASSERT_TRUE(f);
    EXPECT_TRUE(decode_reply(body_of(*f), k, c, 1));
}

TEST(ControlCodec, HelloCarriesTheChallenge) {
    const Challenge c = test_challenge(9);
    const auto frame = encode_hello(c);
    const auto body = body_of(frame);
    EXPECT_EQ(body[4], 1);
    auto back = decode_hello(body);
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_EQ(*back, c);
    // A request is not a hello.
    EXPECT_FALSE(decode_hello(request_body({"status", {}}, test_key(1), c, 1)));
}

TEST(ControlCodec, EveryFlippedBitFailsTheMac) {
    const Key k = test_key(4);
    const Challenge c = test_challenge(4);
    const auto body = request_body({"rest", {{"countdown_s", 3}}}, k, c, 5);
    for (size_t byte = 0; byte < body.size(); ++byte) {
        for (int bit = 0; bit < 8; ++bit) {
            auto b = body;
            b[byte] ^= uint8_t(1 << bit);
            Reject why{};
            auto r = decode_request(b, k, c, 5, &why);
            ASSERT_FALSE(r) << "byte " << byte << " bit " << bit;
            if (byte < 4)
                EXPECT_EQ(why, Reject::bad_magic) << byte;
            else if (byte >= 6 && byte < 12)  // json_len / data_len: the framing no longer adds up
                EXPECT_EQ(why, Reject::malformed) << byte;
            else
                EXPECT_EQ(why, Reject::bad_mac) << "byte " << byte << " bit " << bit;
        }
    }
    // The key and the challenge are covered too.
    for (size_t i = 0; i < k.size(); ++i) {
        Key k2 = k;
        k2[i] ^= 1;
        EXPECT_EQ(reject_of(body, k2, c, 5), Reject::bad_mac);
    }
    for (size_t i = 0; i < c.size(); ++i) {
        Challenge c2 = c;
        c2[i] ^= 0x80;
        EXPECT_EQ(reject_of(body, k, c2, 5), Reject::bad_mac);
    }
}

TEST(ControlCodec, ReplayBySeqAndByChallenge) {
    const Key k = test_key(5);
    const Challenge c = test_challenge(5);
    const auto first = request_body({"status", {}}, k, c, 1);
    ASSERT_TRUE(decode_request(first, k, c, 1));
    // The same frame again on that connection: the server now expects seq 2.
    EXPECT_EQ(reject_of(first, k, c, 2), Reject::replayed);
    // A seq ahead of time is refused too (no skipping).
    EXPECT_EQ(reject_of(request_body({"status", {}}, k, c, 3), k, c, 2), Reject::replayed);
    // On another connection (another challenge) its MAC fails.
    const Challenge other = test_challenge(6);
    EXPECT_EQ(reject_of(first, k, other, 1), Reject::bad_mac);
    EXPECT_TRUE(mac_matches(first, k, c));
    EXPECT_FALSE(mac_matches(first, k, other));
}

TEST(ControlCodec, SizesAndMagic) {
    const Key k = test_key(6);
    const Challenge c = test_challenge(6);
    EXPECT_EQ(reject_of(std::vector<uint8_t>(kMaxRequestBytes + 1, 'S'), k, c, 1),
              Reject::oversized);
    EXPECT_EQ(reject_of({}, k, c, 1), Reject::malformed);
    EXPECT_EQ(reject_of({'S', 'K', 'C', '1', 2}, k, c, 1), Reject::malformed);
    EXPECT_EQ(reject_of({'S', 'K', 'C', 'P', 2, 0, 0, 0}, k, c, 1), Reject::bad_magic);
    std::vector<uint8_t> garbage(100, 0xAB);
    EXPECT_EQ(reject_of(garbage, k, c, 1), Reject::bad_magic);
    // A request as large as allowed passes; one byte more does not encode.
    std::string big(kMaxRequestBytes - kMinBodyBytes - 100, 'x');
    Request r{"start", {{"name", big}}};
    auto f = encode_request(r, k, c, 1);
    ASSERT_TRUE(f) << f.error().message;
    const size_t json_now = f->size() - kPrefixBytes - kMinBodyBytes;
    r.args["name"] = std::string(big.size() + (kMaxRequestBytes - kMinBodyBytes - json_now), 'x');
    f = encode_request(r, k, c, 1);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->size(), kPrefixBytes + kMaxRequestBytes);
    EXPECT_TRUE(decode_request(body_of(*f), k, c, 1));
    r.args["name"] = r.args["name"].get<std::string>() + "x";
    EXPECT_FALSE(encode_request(r, k, c, 1));
}

TEST(ControlCodec, UnexpectedKindsAndMalformedContent) {
    const Key k = test_key(7);
    const Challenge c = test_challenge(7);
    const std::string good = R"({"cmd":"status","args":{}})";
    // Authentic, but a hello or a reply (e.g. the box's own reply reflected back to it).
    EXPECT_EQ(reject_of(forged(1, 0, 1, good, {}, k, c), k, c, 1), Reject::unexpected_kind);
    EXPECT_EQ(reject_of(forged(3, 0, 1, good, {}, k, c), k, c, 1), Reject::unexpected_kind);
    EXPECT_EQ(reject_of(forged(9, 0, 1, good, {}, k, c), k, c, 1), Reject::unexpected_kind);
    auto reply = encode_reply(Reply{}, k, c, 1);
    ASSERT_TRUE(reply);
    EXPECT_EQ(reject_of(body_of(*reply), k, c, 1), Reject::unexpected_kind);
    // The forger itself is right.
    EXPECT_TRUE(decode_request(forged(2, 0, 1, good, {}, k, c), k, c, 1));
    for (const std::string& json : {
             std::string(""),
             std::string("{"),
             std::string("[]"),
             std::string("\"status\""),
             std::string(R"({"args":{}})"),
             std::string(R"({"cmd":""})"),
             std::string(R"({"cmd":"Status"})"),
             std::string(R"({"cmd":"st_atus"})"),
             std::string(R"({"cmd":"status1"})"),
             std::string(R"({"cmd":")") + std::string(33, 'a') + "\"}",
             std::string(R"({"cmd":7})"),
             std::string(R"({"cmd":"status","args":[]})"),
             std::string(R"({"cmd":"status","args":null})"),
             std::string(R"({"cmd":"status","extra":1})"),
             std::string(R"({"cmd":"status"} trailing)"),
             std::string("{\"cmd\":\"st\xff\"}"),
         })
        EXPECT_EQ(reject_of(forged(2, 0, 1, json, {}, k, c), k, c, 1), Reject::malformed) << json;
    EXPECT_TRUE(decode_request(
        forged(2, 0, 1, R"({"cmd":")" + std::string(32, 'a') + "\"}", {}, k, c), k, c, 1));
    // Reserved byte set, or data in a request.
    EXPECT_EQ(reject_of(forged(2, 1, 1, good, {}, k, c), k, c, 1), Reject::malformed);
    EXPECT_EQ(reject_of(forged(2, 0, 1, good, {1, 2, 3}, k, c), k, c, 1), Reject::malformed);
    // The encoder refuses what the decoder would.
    EXPECT_FALSE(encode_request({"Status", {}}, k, c, 1));
    EXPECT_FALSE(encode_request({"", {}}, k, c, 1));
    EXPECT_FALSE(encode_request({"status", nlohmann::json::array()}, k, c, 1));
}

TEST(ControlCodec, RejectNames) {
    EXPECT_STREQ(reject_name(Reject::bad_mac), "bad_mac");
    EXPECT_STREQ(reject_name(Reject::unexpected_kind), "unexpected_kind");
}

class ControlKeyFile : public ::testing::Test {
  protected:
    void SetUp() override {
        std::string templ = (fs::temp_directory_path() / "skincap-key-XXXXXX").string();
        ASSERT_NE(::mkdtemp(templ.data()), nullptr);
        dir_ = templ;
    }
    void TearDown() override { fs::remove_all(dir_); }
    fs::path write(const std::string& name, const std::string& text, fs::perms mode) {
        const fs::path p = dir_ / name;
        std::ofstream(p) << text;
        fs::permissions(p, mode);
        return p;
    }
    fs::path dir_;
};

TEST_F(ControlKeyFile, WriteThenLoad) {
    const fs::path p = dir_ / "control.key";
    ASSERT_TRUE(write_new_key(p));
    EXPECT_EQ(fs::status(p).permissions() & fs::perms::all,
              fs::perms::owner_read | fs::perms::owner_write);
    auto k = load_key(p);
    ASSERT_TRUE(k) << k.error().message;
    EXPECT_NE(*k, Key{});
    std::ifstream in(p);
    std::string text;
    std::getline(in, text);
    EXPECT_EQ(text, key_to_hex(*k));
    // Never overwritten.
    auto again = write_new_key(p);
    ASSERT_FALSE(again);
    EXPECT_NE(again.error().message.find("already exists"), std::string::npos);
    EXPECT_EQ(*load_key(p), *k);
    // Two keys differ.
    ASSERT_TRUE(write_new_key(dir_ / "other.key"));
    EXPECT_NE(*load_key(dir_ / "other.key"), *k);
    // A missing folder is named.
    auto nodir = write_new_key(dir_ / "no" / "such.key");
    ASSERT_FALSE(nodir);
    EXPECT_NE(nodir.error().message.find("such.key"), std::string::npos);
}

TEST_F(ControlKeyFile, FormatsAccepted) {
    const std::string hex(64, 'a');
    const auto owner = fs::perms::owner_read | fs::perms::owner_write;
    for (const std::string& text : {hex, hex + "\n", hex + "\r\n", std::string(64, 'F')}) {
        auto k = load_key(write("k", text, owner));
        ASSERT_TRUE(k) << k.error().message;
        fs::remove(dir_ / "k");
    }
    auto k = load_key(write("k", std::string(62, '0') + "1f\n", owner));
    ASSERT_TRUE(k);
    EXPECT_EQ((*k)[31], 0x1f);
    EXPECT_EQ((*k)[0], 0);
}

TEST_F(ControlKeyFile, Errors) {
    const auto owner = fs::perms::owner_read | fs::perms::owner_write;
    const std::string hex(64, '0');
    auto missing = load_key(dir_ / "absent.key");
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.error().code, Errc::not_found);
    EXPECT_NE(missing.error().message.find("absent.key"), std::string::npos);

    for (const std::string& text : {std::string(), hex.substr(1), hex + "0", hex + "\n\n",
                                    std::string(63, '0') + "g", " " + hex, hex + " "}) {
        const fs::path p = write("bad.key", text, owner);
        auto r = load_key(p);
        ASSERT_FALSE(r) << text;
        EXPECT_EQ(r.error().code, Errc::parse_error);
        EXPECT_NE(r.error().message.find("bad.key"), std::string::npos);
        EXPECT_NE(r.error().message.find("64 hex digits"), std::string::npos);
        fs::remove(p);
    }

    // Readable by group or others: refused, naming the file and the mode.
    for (auto extra : {fs::perms::group_read, fs::perms::others_read, fs::perms::group_write}) {
        const fs::path p = write("open.key", hex, owner | extra);
        auto r = load_key(p);
        ASSERT_FALSE(r);
        EXPECT_NE(r.error().message.find("open.key"), std::string::npos) << r.error().message;
        EXPECT_NE(r.error().message.find("mode 06"), std::string::npos) << r.error().message;
        fs::remove(p);
    }
    const fs::path p = write("g.key", hex, owner | fs::perms::group_read);
    EXPECT_NE(load_key(p).error().message.find("mode 0640"), std::string::npos);

    // A folder is not a key file.
    auto d = load_key(dir_);
    ASSERT_FALSE(d);
    EXPECT_NE(d.error().message.find(dir_.string()), std::string::npos);
}

TEST(ControlCodec, RandomChallengesDiffer) {
    auto a = random_challenge();
    auto b = random_challenge();
    ASSERT_TRUE(a && b);
    EXPECT_NE(*a, *b);
}

}  // namespace
