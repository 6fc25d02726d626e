#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# tshark with tools/wireshark/skincap.lua reads a capture of real encoded datagrams (written by
# wire_capture_writer) and must decode the header, metadata and announce fields exactly.
#   test_wire_dissector.sh WRITER LUA_SCRIPT WORK_DIR   (WRITER: [emulator ...] program)
set -eu
writer=$1 lua=$2 dir=$3
if ! command -v tshark >/dev/null 2>&1; then
  echo "SKIPPED: tshark is missing (Debian package tshark; scripts/install-deps.sh installs it)"
  exit 77
fi
mkdir -p "$dir"
# Unquoted: WRITER may be an emulator command line followed by the program (a cross build).
# shellcheck disable=SC2086
$writer pcap "$dir/wire.pcap" "$dir/expected.tsv"
ts() { tshark -r "$dir/wire.pcap" -X "lua_script:$lua" -T fields "$@" 2>"$dir/tshark.err"; }

ts -e skincap.type -e skincap.stream_id -e skincap.frame_id -e skincap.fragment_index \
   -e skincap.fragment_count -e skincap.vertex_count -e skincap.box_name >"$dir/got.tsv"
if ! diff -u "$dir/expected.tsv" "$dir/got.tsv"; then
  echo "FAIL: header fields differ"; cat "$dir/tshark.err"; exit 1
fi
# Every checksum verifies; the metadata of fragment 0 of each of the 4 frames (the last one a
# sleeve's keyframe).
bad=$(ts -e skincap.checksum_good | grep -vc '^1$' || true)
[ "$bad" = 0 ] || { echo "FAIL: $bad datagrams without a good CRC-32C"; exit 1; }
meta=$(ts -Y skincap.flags.meta==1 -e skincap.frame_id -e skincap.meta.processing_latency_ns \
         -e skincap.meta.late_triggers -e skincap.total_vertices | tr '\t' ' ')
want="0 4200000 1 800
1 4200000 1 
2 4200000 1 
3 4200000 1 60"
[ "$meta" = "$want" ] || { echo "FAIL: metadata: got"; echo "$meta"; exit 1; }
# The sleeve's period (12 around, open along) in its keyframe, and on no other datagram.
per=$(ts -Y skincap.flags.periodic==1 -e skincap.frame_id -e skincap.period_u \
        -e skincap.period_v -e skincap.total_vertices | tr '\t' ' ')
[ "$per" = "3 12 0 60" ] || { echo "FAIL: period: got '$per'"; exit 1; }
nper=$(ts -Y skincap.period_u -e skincap.frame_id | wc -l)
[ "$nper" = 1 ] || { echo "FAIL: period fields on $nper datagrams"; exit 1; }
ann=$(ts -Y skincap.type==2 -e skincap.announce.frame_rate_mhz -e skincap.announce.vertex_count \
        -e skincap.announce.keyframe_interval | tr '\t' ' ')
[ "$ann" = "60000 800 60" ] || { echo "FAIL: announce: got '$ann'"; exit 1; }
echo "tshark decoded $(wc -l <"$dir/got.tsv") skincap datagrams as expected"
