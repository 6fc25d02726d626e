// SPDX-License-Identifier: Apache-2.0
// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78, initial value and final XOR 0xFFFFFFFF):
// the checksum of every skincap datagram. Check value: crc32c("123456789") = 0xE3069283.
#pragma once

#include <cstdint>
#include <span>

namespace skincap::net {

// Continues a running CRC: crc32c_update(crc32c_update(0, a), b) == crc32c(a then b).
uint32_t crc32c_update(uint32_t crc, std::span<const uint8_t> bytes);
inline uint32_t crc32c(std::span<const uint8_t> bytes) {
    return crc32c_update(0, bytes);
}

}  // namespace skincap::net
