# SPDX-License-Identifier: Apache-2.0
# The control channel (docs/control-protocol.md). skincap_net_control_codec: frames, MACs and
# requests (libsodium's HMAC-SHA-256, JSON bodies); pure, so the fuzz tree fuzzes its decoders.
# skincap_net_control: its TCP transport (server on the box, client on the workstation).
add_library(skincap_net_control_codec STATIC src/control_codec.cpp)
target_include_directories(skincap_net_control_codec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_net_control_codec PUBLIC skincap_core_base nlohmann_json::nlohmann_json
                                                PRIVATE PkgConfig::SODIUM)
skincap_component(skincap_net_control_codec)
if(NOT SKINCAP_FUZZ)
  add_library(skincap_net_control STATIC src/control_client.cpp src/control_server.cpp)
  target_link_libraries(skincap_net_control PUBLIC skincap_net_control_codec Boost::headers
                                                   Threads::Threads)
  skincap_component(skincap_net_control)
endif()
