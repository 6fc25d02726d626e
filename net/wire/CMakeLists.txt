# SPDX-License-Identifier: Apache-2.0
# skincap_net_wire: the wire format (docs/wire-format.md: types, CRC, codec, encoder, decoder) and
# the stream recording (docs/stream-recording.md). Pure: core's base only, no crypto, no JSON.
add_library(skincap_net_wire STATIC
  src/crc32c.cpp
  src/wire_codec.cpp
  src/wire_encoder.cpp
  src/wire_decoder.cpp
  src/stream_recording.cpp
)
target_include_directories(skincap_net_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_net_wire PUBLIC skincap_core_base)
skincap_component(skincap_net_wire)
