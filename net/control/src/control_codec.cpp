// SPDX-License-Identifier: Apache-2.0
// The control channel's codec (control.hpp; spec docs/control-protocol.md).
#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "skincap/net/control/control.hpp"

namespace skincap::net::control {

namespace {

constexpr uint8_t kMagic[4] = {'S', 'K', 'C', '1'};

bool sodium_ready() {
    return ::sodium_init() >= 0;  // idempotent and thread-safe; 1 = already initialised
}

void put_u16(std::vector<uint8_t>& out, uint16_t v) {
    out.push_back(uint8_t(v));
    out.push_back(uint8_t(v >> 8));
}
void put_u32(std::vector<uint8_t>& out, uint32_t v) {
    for (int i = 0; i < 4; ++i)
        out.push_back(uint8_t(v >> (8 * i)));
}
void put_u64(std::vector<uint8_t>& out, uint64_t v) {
    for (int i = 0; i < 8; ++i)
        out.push_back(uint8_t(v >> (8 * i)));
}
uint16_t get_u16(const uint8_t* p) {
    return uint16_t(p[0] | p[1] << 8);
}
uint32_t get_u32(const uint8_t* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
uint64_t get_u64(const uint8_t* p) {
    return uint64_t(get_u32(p)) | uint64_t(get_u32(p + 4)) << 32;
}

// HMAC-SHA-256 over challenge || signed (the body up to its MAC).
void compute_mac(std::span<const uint8_t> signed_bytes, const Key& key, const Challenge& challenge,
                 uint8_t out[kMacBytes]) {
    crypto_auth_hmacsha256_state st;
    crypto_auth_hmacsha256_init(&st, key.data(), key.size());
    crypto_auth_hmacsha256_update(&st, challenge.data(), challenge.size());
    crypto_auth_hmacsha256_update(&st, signed_bytes.data(), signed_bytes.size());
    crypto_auth_hmacsha256_final(&st, out);
    sodium_memzero(&st, sizeof st);
}

// The header fields of a body whose size and lengths add up.
struct Parsed {
    Kind kind{};
    uint8_t kind_byte = 0;
    uint8_t reserved = 0;
    uint64_t seq = 0;
    std::span<const uint8_t> json, data, signed_bytes, mac;
};

// Size, magic and lengths: the framing, checked before anything else.
Result<Parsed> parse_frame(std::span<const uint8_t> body, size_t max_bytes, const char* what,
                           Reject* why) {
    auto fail = [&](Reject r, const std::string& msg) -> Error {
        if (why != nullptr)
            *why = r;
        return make_error(Errc::parse_error, std::string(what) + ": " + msg);
    };
    if (body.size() > max_bytes)
        return fail(Reject::oversized,
                    std::to_string(body.size()) + " bytes, more than " + std::to_string(max_bytes));
    if (body.size() < 4 || std::memcmp(body.data(), kMagic, 4) != 0)
        return fail(body.size() < 4 ? Reject::malformed : Reject::bad_magic,
                    body.size() < 4 ? "shorter than its magic" : "magic is not \"SKC1\"");
    if (body.size() < kMinBodyBytes)
        return fail(Reject::malformed, std::to_string(body.size()) + " bytes, shorter than the " +
                                           std::to_string(kMinBodyBytes) + " of header and MAC");
    Parsed p;
    const uint8_t* b = body.data();
    p.kind_byte = b[4];
    p.kind = Kind(b[4]);
    p.reserved = b[5];
    const size_t json_len = get_u16(b + 6);
    const size_t data_len = get_u32(b + 8);
    p.seq = get_u64(b + 12);
    if (kHeaderBytes + json_len + data_len + kMacBytes != body.size())
        return fail(Reject::malformed, "json_len " + std::to_string(json_len) + " + data_len " +
                                           std::to_string(data_len) + " do not match its " +
                                           std::to_string(body.size()) + " bytes");
    p.json = body.subspan(kHeaderBytes, json_len);
    p.data = body.subspan(kHeaderBytes + json_len, data_len);
    p.signed_bytes = body.first(body.size() - kMacBytes);
    p.mac = body.last(kMacBytes);
    return p;
}

bool verify(const Parsed& p, const Key& key, const Challenge& challenge) {
    uint8_t mac[kMacBytes];
    compute_mac(p.signed_bytes, key, challenge, mac);
    // crypto_verify_32 is the constant-time comparison crypto_auth_hmacsha256_verify makes.
    return crypto_verify_32(mac, p.mac.data()) == 0;
}

std::vector<uint8_t> build(Kind kind, uint64_t seq, const std::string& json,
                           std::span<const uint8_t> data, const Key* key,
                           const Challenge& challenge) {
    std::vector<uint8_t> out;
    const size_t body = kHeaderBytes + json.size() + data.size() + kMacBytes;
    out.reserve(kPrefixBytes + body);
    put_u32(out, uint32_t(body));
    out.insert(out.end(), kMagic, kMagic + 4);
    out.push_back(uint8_t(kind));
    out.push_back(0);
    put_u16(out, uint16_t(json.size()));
    put_u32(out, uint32_t(data.size()));
    put_u64(out, seq);
    out.insert(out.end(), json.begin(), json.end());
    out.insert(out.end(), data.begin(), data.end());
    uint8_t mac[kMacBytes] = {};
    if (key != nullptr)
        compute_mac(std::span<const uint8_t>(out).subspan(kPrefixBytes), *key, challenge, mac);
    out.insert(out.end(), mac, mac + kMacBytes);
    return out;
}

// Invalid UTF-8 in a string is replaced (U+FFFD) rather than thrown about.
std::string dump(const nlohmann::json& j) {
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

nlohmann::json parse_json(std::span<const uint8_t> bytes) {
    const char* p = reinterpret_cast<const char*>(bytes.data());
    return nlohmann::json::parse(p, p + bytes.size(), nullptr, /*allow_exceptions=*/false);
}

int hex_digit(char c) {
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

std::string quoted(const std::filesystem::path& p) {
    return "'" + p.string() + "'";
}

}  // namespace

const char* reject_name(Reject r) {
    switch (r) {
        case Reject::oversized:
            return "oversized";
        case Reject::bad_magic:
            return "bad_magic";
        case Reject::bad_mac:
            return "bad_mac";
        case Reject::replayed:
            return "replayed";
        case Reject::malformed:
            return "malformed";
        case Reject::unexpected_kind:
            return "unexpected_kind";
    }
    return "?";
}

bool valid_command(std::string_view cmd) {
    if (cmd.empty() || cmd.size() > kMaxCommandChars)
        return false;
    for (char c : cmd)
        if (!((c >= 'a' && c <= 'z') || c == '-'))
            return false;
    return true;
}

uint32_t read_prefix(std::span<const uint8_t> prefix) {
    return prefix.size() < kPrefixBytes ? 0 : get_u32(prefix.data());
}

// --- key file ---

std::string key_to_hex(const Key& key) {
    static const char* digits = "0123456789abcdef";
    std::string s;
    for (uint8_t b : key) {
        s.push_back(digits[b >> 4]);
        s.push_back(digits[b & 15]);
    }
    return s;
}

Result<Key> load_key(const std::filesystem::path& file) {
    const std::string name = "control key " + quoted(file);
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY);
    if (fd < 0) {
        const int e = errno;
        return make_error(e == ENOENT ? Errc::not_found : Errc::io_error,
                          name + ": cannot open it: " + std::strerror(e));
    }
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return make_error(Errc::invalid_argument, name + ": not a regular file");
    }
    if ((st.st_mode & 077) != 0) {
        ::close(fd);
        char mode[8];
        std::snprintf(mode, sizeof mode, "%04o", unsigned(st.st_mode & 07777));
        return make_error(Errc::invalid_argument, name + ": group or others may access it (mode " +
                                                      mode + "); make it private: chmod 600 " +
                                                      quoted(file));
    }
    char buf[132];
    size_t n = 0;
    for (;;) {
        const ssize_t got = ::read(fd, buf + n, sizeof buf - n);
        if (got < 0 && errno == EINTR)
            continue;
        if (got < 0) {
            const int e = errno;
            ::close(fd);
            return make_error(Errc::io_error, name + ": cannot read it: " + std::strerror(e));
        }
        if (got == 0 || (n += size_t(got)) == sizeof buf)
            break;
    }
    ::close(fd);
    std::string_view text(buf, n);
    if (!text.empty() && text.back() == '\n')
        text.remove_suffix(1);
    if (!text.empty() && text.back() == '\r')
        text.remove_suffix(1);
    Key key{};
    bool good = text.size() == 2 * key.size();
    for (size_t i = 0; good && i < key.size(); ++i) {
        const int hi = hex_digit(text[2 * i]), lo = hex_digit(text[2 * i + 1]);
        good = hi >= 0 && lo >= 0;
        key[i] = uint8_t(hi << 4 | lo);
    }
    sodium_memzero(buf, sizeof buf);
    if (!good)
        return make_error(
            Errc::parse_error,
            name + ": expected 64 hex digits (a 32-byte key) and an optional newline");
    return key;
}

Status write_new_key(const std::filesystem::path& file) {
    const std::string name = "control key " + quoted(file);
    if (!sodium_ready())
        return make_error(Errc::internal, name + ": libsodium failed to initialise");
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd < 0) {
        const int e = errno;
        if (e == EEXIST)
            return make_error(Errc::invalid_argument, name + ": already exists; not overwritten");
        return make_error(e == ENOENT ? Errc::not_found : Errc::io_error,
                          name + ": cannot create it: " + std::strerror(e));
    }
    Key key{};
    randombytes_buf(key.data(), key.size());
    std::string text = key_to_hex(key) + "\n";
    sodium_memzero(key.data(), key.size());
    bool good = ::fchmod(fd, 0600) == 0;  // whatever the umask
    for (size_t off = 0; good && off < text.size();) {
        const ssize_t w = ::write(fd, text.data() + off, text.size() - off);
        if (w < 0 && errno == EINTR)
            continue;
        good = w > 0;
        off += good ? size_t(w) : 0;
    }
    const int e = errno;
    good = good && ::fsync(fd) == 0;
    sodium_memzero(text.data(), text.size());
    if (::close(fd) != 0 || !good) {
        ::unlink(file.c_str());
        return make_error(Errc::io_error, name + ": cannot write it: " + std::strerror(e));
    }
    return {};
}

Result<Challenge> random_challenge() {
    if (!sodium_ready())
        return make_error(Errc::internal, "libsodium failed to initialise");
    Challenge c{};
    randombytes_buf(c.data(), c.size());
    return c;
}

// --- hello ---

std::vector<uint8_t> encode_hello(const Challenge& challenge) {
    const nlohmann::json j = {{"protocol", kProtocolVersion}};
    return build(Kind::hello, 0, dump(j), challenge, nullptr, challenge);
}

Result<Challenge> decode_hello(std::span<const uint8_t> body) {
    auto p = parse_frame(body, kMaxRequestBytes, "hello", nullptr);
    if (!p)
        return p.error();
    if (p->kind != Kind::hello || p->reserved != 0 || p->seq != 0 ||
        p->data.size() != sizeof(Challenge))
        return make_error(Errc::parse_error,
                          "hello: not a hello (kind, reserved, seq or challenge size wrong)");
    const nlohmann::json j = parse_json(p->json);
    if (!j.is_object() || !j.contains("protocol") || !j["protocol"].is_number_unsigned())
        return make_error(Errc::parse_error, "hello: its JSON has no protocol version");
    if (j["protocol"].get<uint64_t>() != kProtocolVersion)
        return make_error(Errc::not_supported, "hello: the box speaks control protocol " +
                                                   j["protocol"].dump() + ", this program " +
                                                   std::to_string(kProtocolVersion));
    Challenge c{};
    std::memcpy(c.data(), p->data.data(), c.size());
    return c;
}

// --- request ---

Result<std::vector<uint8_t>> encode_request(const Request& request, const Key& key,
                                            const Challenge& challenge, uint64_t seq) {
    if (!valid_command(request.command))
        return make_error(Errc::invalid_argument,
                          "request: command '" + request.command + "' is not 1..32 of [a-z-]");
    if (!request.args.is_object() && !request.args.is_null())
        return make_error(Errc::invalid_argument,
                          "request " + request.command + ": args are not a JSON object");
    const nlohmann::json args = request.args.is_null() ? nlohmann::json::object() : request.args;
    const std::string json = dump({{"cmd", request.command}, {"args", args}});
    if (kHeaderBytes + json.size() + kMacBytes > kMaxRequestBytes)
        return make_error(Errc::invalid_argument,
                          "request " + request.command + ": " + std::to_string(json.size()) +
                              " bytes of JSON, more than a request may carry");
    return build(Kind::request, seq, json, {}, &key, challenge);
}

Result<Request> decode_request(std::span<const uint8_t> body, const Key& key,
                               const Challenge& challenge, uint64_t expected_seq, Reject* why) {
    auto p = parse_frame(body, kMaxRequestBytes, "request", why);
    if (!p)
        return p.error();
    auto fail = [&](Reject r, const std::string& msg) -> Error {
        if (why != nullptr)
            *why = r;
        return make_error(Errc::parse_error, "request: " + msg);
    };
    if (!verify(*p, key, challenge))
        return fail(Reject::bad_mac,
                    "MAC does not match (other key, altered, or another "
                    "connection's)");
    if (p->kind != Kind::request)
        return fail(Reject::unexpected_kind,
                    "kind " + std::to_string(p->kind_byte) + " is not a request (2)");
    if (p->seq != expected_seq)
        return fail(Reject::replayed,
                    "seq " + std::to_string(p->seq) + ", expected " + std::to_string(expected_seq));
    if (p->reserved != 0)
        return fail(Reject::malformed, "reserved byte is not 0");
    if (!p->data.empty())
        return fail(Reject::malformed, "a request carries no data");
    const nlohmann::json j = parse_json(p->json);
    if (!j.is_object())
        return fail(Reject::malformed, "JSON is not an object");
    Request r;
    bool has_cmd = false;
    for (const auto& [k, v] : j.items()) {
        if (k == "cmd" && v.is_string() && valid_command(v.get_ref<const std::string&>())) {
            r.command = v.get<std::string>();
            has_cmd = true;
        } else if (k == "args" && v.is_object()) {
            r.args = v;
        } else {
            return fail(Reject::malformed, "field '" + k + "' is unknown or invalid");
        }
    }
    if (!has_cmd)
        return fail(Reject::malformed, "no cmd");
    return r;
}

// --- reply ---

Result<std::vector<uint8_t>> encode_reply(const Reply& reply, const Key& key,
                                          const Challenge& challenge, uint64_t seq) {
    if (!reply.body.is_object() && !reply.body.is_null())
        return make_error(Errc::invalid_argument, "reply: body is not a JSON object");
    if (reply.data.size() > kMaxReplyDataBytes)
        return make_error(Errc::invalid_argument, "reply: " + std::to_string(reply.data.size()) +
                                                      " bytes of data, more than 1 MiB");
    const std::string json =
        dump({{"ok", reply.ok},
              {"error", reply.error},
              {"body", reply.body.is_null() ? nlohmann::json::object() : reply.body}});
    if (json.size() > kMaxJsonBytes)
        return make_error(Errc::invalid_argument, "reply: " + std::to_string(json.size()) +
                                                      " bytes of JSON, more than 65535");
    return build(Kind::reply, seq, json, reply.data, &key, challenge);
}

Result<Reply> decode_reply(std::span<const uint8_t> body, const Key& key,
                           const Challenge& challenge, uint64_t expected_seq, Reject* why) {
    auto p = parse_frame(body, kMaxReplyBytes, "reply", why);
    if (!p)
        return p.error();
    auto fail = [&](Reject r, const std::string& msg) -> Error {
        if (why != nullptr)
            *why = r;
        return make_error(Errc::parse_error, "reply: " + msg);
    };
    if (!verify(*p, key, challenge))
        return fail(Reject::bad_mac, "MAC does not match: not from a box holding this key");
    if (p->kind != Kind::reply)
        return fail(Reject::unexpected_kind,
                    "kind " + std::to_string(p->kind_byte) + " is not a reply (3)");
    if (p->seq != expected_seq)
        return fail(Reject::replayed,
                    "seq " + std::to_string(p->seq) + ", expected " + std::to_string(expected_seq));
    if (p->reserved != 0)
        return fail(Reject::malformed, "reserved byte is not 0");
    if (p->data.size() > kMaxReplyDataBytes)
        return fail(Reject::malformed, "more than 1 MiB of data");
    const nlohmann::json j = parse_json(p->json);
    if (!j.is_object() || !j.contains("ok") || !j["ok"].is_boolean())
        return fail(Reject::malformed, "JSON is not an object with a boolean 'ok'");
    Reply r;
    r.ok = j["ok"].get<bool>();
    if (auto it = j.find("error"); it != j.end()) {
        if (!it->is_string())
            return fail(Reject::malformed, "'error' is not a string");
        r.error = it->get<std::string>();
    }
    if (auto it = j.find("body"); it != j.end()) {
        if (!it->is_object())
            return fail(Reject::malformed, "'body' is not an object");
        r.body = *it;
    }
    r.data.assign(p->data.begin(), p->data.end());
    return r;
}

bool mac_matches(std::span<const uint8_t> body, const Key& key, const Challenge& challenge) {
    auto p = parse_frame(body, kMaxReplyBytes, "frame", nullptr);
    return p && verify(*p, key, challenge);
}

}  // namespace skincap::net::control
