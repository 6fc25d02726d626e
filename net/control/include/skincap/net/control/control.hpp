// SPDX-License-Identifier: Apache-2.0
// The control channel's codec (workstation -> box, over TCP): frames, HMAC-SHA-256 over the
// connection's challenge, the sequence rule, the key file. The one spec is
// docs/control-protocol.md; the transport is control_server.hpp / control_client.hpp.
//
// Pure: no sockets, threads or clocks, so the fuzz tree builds it. Every decoder takes a frame's
// body (what follows the u32 length prefix); every encoder returns a whole frame (prefix and
// body), ready to send. Errors are values; nothing here throws.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::net::control {

using Key = std::array<uint8_t, 32>;        // the pre-shared key
using Challenge = std::array<uint8_t, 16>;  // the box's per-connection random challenge

constexpr uint16_t kDefaultPort = 9871;
constexpr uint32_t kProtocolVersion = 1;
constexpr size_t kPrefixBytes = 4;   // u32 little-endian body length
constexpr size_t kHeaderBytes = 20;  // magic .. seq
constexpr size_t kMacBytes = 32;
constexpr size_t kMinBodyBytes = kHeaderBytes + kMacBytes;
constexpr size_t kMaxRequestBytes = 4096;       // a request's body, at most
constexpr size_t kMaxReplyDataBytes = 1 << 20;  // a reply's binary data (file chunk), at most
constexpr size_t kMaxJsonBytes = 65535;         // json_len is a u16
constexpr size_t kMaxReplyBytes = kHeaderBytes + kMaxJsonBytes + kMaxReplyDataBytes + kMacBytes;
constexpr size_t kMaxCommandChars = 32;

enum class Kind : uint8_t { hello = 1, request = 2, reply = 3 };

// Why a frame was refused. The box closes the connection without a reply on any of them.
enum class Reject {
    oversized,        // body longer than allowed (the length prefix alone tells)
    bad_magic,        // not "SKC1"
    bad_mac,          // HMAC-SHA-256 wrong: other key, altered bytes, or another connection's
    replayed,         // authentic but not the next seq (or, seen by the server, an old challenge)
    malformed,        // lengths, reserved byte, data in a request, JSON, cmd or args wrong
    unexpected_kind,  // authentic but not a request (a hello or reply sent to the box)
};
const char* reject_name(Reject r);

struct Request {
    std::string command;
    nlohmann::json args = nlohmann::json::object();
};

struct Reply {
    bool ok = true;
    std::string error;  // why, when !ok
    nlohmann::json body = nlohmann::json::object();
    std::vector<uint8_t> data;  // binary (fetch: the file's bytes), at most kMaxReplyDataBytes
};

// --- the key file: 64 hex digits and an optional newline, mode 0600 ---
// Refuses a missing, unreadable or malformed file, or one that group or others may access;
// every error names the file (never the key).
Result<Key> load_key(const std::filesystem::path& file);
// A new random key, written with mode 0600; refuses to overwrite an existing file. The folder
// must exist.
Status write_new_key(const std::filesystem::path& file);
std::string key_to_hex(const Key& key);

// A fresh random challenge (libsodium's randombytes_buf); fails only if libsodium cannot start.
Result<Challenge> random_challenge();

// The u32 little-endian length at the start of a frame (at least kPrefixBytes).
uint32_t read_prefix(std::span<const uint8_t> prefix);

// --- hello: box -> workstation, once, right after the connection is accepted ---
// Not authenticated itself (its MAC field is zero); the challenge it carries is bound by every
// later MAC on the connection.
std::vector<uint8_t> encode_hello(const Challenge& challenge);
Result<Challenge> decode_hello(std::span<const uint8_t> body);

// --- request: workstation -> box ---
// cmd must be 1..32 characters of [a-z-], args an object (null, as from `{}`, is sent as an
// empty object) and the body at most kMaxRequestBytes.
Result<std::vector<uint8_t>> encode_request(const Request& request, const Key& key,
                                            const Challenge& challenge, uint64_t seq);
// `why` (if given) receives the cause on failure. The checks run in the spec's order: size,
// magic, lengths, MAC (constant time), kind, seq, content. Unauthenticated bytes beyond the
// framing are never interpreted.
Result<Request> decode_request(std::span<const uint8_t> body, const Key& key,
                               const Challenge& challenge, uint64_t expected_seq,
                               Reject* why = nullptr);

// --- reply: box -> workstation, one per authenticated request, with the request's seq ---
// body an object (null is sent as an empty object), data at most kMaxReplyDataBytes.
Result<std::vector<uint8_t>> encode_reply(const Reply& reply, const Key& key,
                                          const Challenge& challenge, uint64_t seq);
Result<Reply> decode_reply(std::span<const uint8_t> body, const Key& key,
                           const Challenge& challenge, uint64_t expected_seq,
                           Reject* why = nullptr);

// True if the body's MAC is right for this key and challenge (sizes and lengths checked first).
// The server uses it to tell a replay from an earlier connection from a wrong key.
bool mac_matches(std::span<const uint8_t> body, const Key& key, const Challenge& challenge);

// cmd's rule: 1..32 characters of [a-z-].
bool valid_command(std::string_view cmd);

}  // namespace skincap::net::control
