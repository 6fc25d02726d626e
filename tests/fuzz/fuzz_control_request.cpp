// SPDX-License-Identifier: Apache-2.0
// libFuzzer: control channel frames come from the network (docs/control-protocol.md). The box's
// request decoder and the workstation's reply and hello decoders must refuse anything malformed
// with a cause, never crash, and accept only what re-encodes to the same request. Each input is
// tried as it is and with its MAC made right (the fuzzer's key and challenge), so that mutations
// get past the MAC into the header checks and the JSON.
#include <sodium.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "skincap/net/control/control.hpp"

namespace {

using namespace skincap::net::control;

// The seeds in tests/fuzz/corpus/fuzz_control_request are MAC'd with these.
Key fuzz_key() {
    Key k{};
    for (size_t i = 0; i < k.size(); ++i)
        k[i] = uint8_t(i);
    return k;
}
Challenge fuzz_challenge() {
    Challenge c{};
    for (size_t i = 0; i < c.size(); ++i)
        c[i] = uint8_t(0xC0 + i);
    return c;
}

void fix_mac(std::vector<uint8_t>& b, const Key& k, const Challenge& c) {
    if (b.size() < kMacBytes)
        return;
    crypto_auth_hmacsha256_state st;
    crypto_auth_hmacsha256_init(&st, k.data(), k.size());
    crypto_auth_hmacsha256_update(&st, c.data(), c.size());
    crypto_auth_hmacsha256_update(&st, b.data(), b.size() - kMacBytes);
    crypto_auth_hmacsha256_final(&st, b.data() + b.size() - kMacBytes);
}

uint64_t seq_of(std::span<const uint8_t> b) {
    uint64_t s = 0;
    for (size_t i = 0; i < 8 && 12 + i < b.size(); ++i)
        s |= uint64_t(b[12 + i]) << (8 * i);
    return s;
}

void check(std::span<const uint8_t> body, const Key& k, const Challenge& c) {
    // The seq the body claims, and another: the second must fail if the first passed.
    const uint64_t seq = seq_of(body);
    Reject why{};
    auto req = decode_request(body, k, c, seq, &why);
    if (req) {
        if (!valid_command(req->command) || !req->args.is_object() ||
            body.size() > kMaxRequestBytes)
            __builtin_trap();
        if (decode_request(body, k, c, seq + 1, &why) || why != Reject::replayed)
            __builtin_trap();
        auto again = encode_request(*req, k, c, seq);
        if (!again)
            __builtin_trap();
        auto back =
            decode_request(std::span<const uint8_t>(*again).subspan(kPrefixBytes), k, c, seq);
        if (!back || back->command != req->command || back->args != req->args)
            __builtin_trap();
    } else if (static_cast<int>(why) < 0 || static_cast<int>(why) > 5) {
        __builtin_trap();
    }
    auto rep = decode_reply(body, k, c, seq, &why);
    if (rep && (!rep->body.is_object() || rep->data.size() > kMaxReplyDataBytes))
        __builtin_trap();
    (void)decode_hello(body);
    (void)mac_matches(body, k, c);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const Key key = fuzz_key();
    static const Challenge challenge = fuzz_challenge();
    const std::span<const uint8_t> in(data, size);
    check(in, key, challenge);
    std::vector<uint8_t> fixed(data, data + size);
    fix_mac(fixed, key, challenge);
    check(fixed, key, challenge);
    return 0;
}
