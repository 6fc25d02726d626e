#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
# Compares the frame datagrams (type 1) of two stream recordings (docs/stream-recording.md, written by
# `skincap recv --record`) byte for byte, with the fields that depend on the clock masked: capture_ns and
# transmit_ns (header bytes 24..40), crc32c (52..56) and, in fragment 0's metadata block,
# processing_latency_ns (56+32..56+40). Announces (type 2) follow the clock: skipped. Exit 1 on a difference.
#   scripts/compare-streams.py A.skcrec B.skcrec
# e.g. the same PLY folder streamed by two builds with a fixed stream id:
#   skincap recv --listen 127.0.0.1:19801 --out r --record a.skcrec --frames 240 &
#   skincap stream --in MESH --to 127.0.0.1:19801 --rate 120 --stream-id 7
import struct
import sys


def datagrams(path):
    b = open(path, "rb").read()
    if b[:8] != b"SKCSTRM\0":
        sys.exit(f"{path}: not a stream recording")
    i, out = 16, []
    while i + 16 <= len(b):
        magic, n, _ = struct.unpack_from("<IIq", b, i)
        if magic != 0x31435253:
            sys.exit(f"{path}: damaged record at byte {i}")
        d = bytearray(b[i + 16:i + 16 + n])
        i += 16 + n + 4
        if len(d) < 56 or d[5] != 1:
            continue
        d[24:40] = bytes(16)
        d[52:56] = bytes(4)
        if d[6] & 2:
            d[56 + 32:56 + 40] = bytes(8)
        out.append(bytes(d))
    return out


if len(sys.argv) != 3:
    sys.exit(__doc__ or "usage: compare-streams.py A.skcrec B.skcrec")
a, b = datagrams(sys.argv[1]), datagrams(sys.argv[2])
same = sum(x == y for x, y in zip(a, b))
print(f"{len(a)} and {len(b)} frame datagrams, {same} identical (masked: capture_ns, transmit_ns, "
      f"crc32c, processing_latency_ns), {sum(map(len, a))} and {sum(map(len, b))} bytes")
sys.exit(0 if len(a) == len(b) and same == len(a) else 1)
