# --- skincap_net: the wire format codec (docs/wire-format.md). Pure: links skincap_core only, so the
# fuzz tree builds it too. ---
add_library(skincap_net STATIC
  src/crc32c.cpp
  src/wire_codec.cpp
  src/wire_encoder.cpp
  src/wire_decoder.cpp
)
target_include_directories(skincap_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_net PUBLIC skincap_core)
skincap_component(skincap_net)
# --- end of skincap_net ---

# --- skincap_net_udp: the Boost.Asio transport (publisher, receiver), clock offset, stream
# recording. ---
# The stream recording (docs/stream-recording.md) is pure file I/O: it goes into skincap_net so the
# fuzz tree (no Asio) can fuzz its reader.
target_sources(skincap_net PRIVATE src/stream_recording.cpp)
if(NOT SKINCAP_FUZZ)
  add_library(skincap_net_udp STATIC
    src/clock_offset.cpp
    src/stream_receiver.cpp
    src/udp_endpoint.cpp
    src/udp_publisher.cpp
    src/udp_receiver.cpp
  )
  target_link_libraries(skincap_net_udp PUBLIC skincap_net Boost::headers Threads::Threads)
  skincap_component(skincap_net_udp)
endif()
# --- end of skincap_net_udp ---

# --- control channel (docs/control-protocol.md): the codec is pure and goes into skincap_net (the
# fuzz tree fuzzes its decoders); skincap_net_control is its TCP transport (server, client). ---
target_sources(skincap_net PRIVATE src/control_codec.cpp)
target_link_libraries(skincap_net PUBLIC nlohmann_json::nlohmann_json PRIVATE PkgConfig::SODIUM)
if(NOT SKINCAP_FUZZ)
  add_library(skincap_net_control STATIC
    src/control_client.cpp
    src/control_server.cpp
  )
  target_link_libraries(skincap_net_control PUBLIC skincap_net Boost::headers Threads::Threads)
  skincap_component(skincap_net_control)
endif()
# --- end of control channel ---
