# SPDX-License-Identifier: Apache-2.0
# skincap_net_udp: the mesh stream's Boost.Asio transport (endpoint, publisher, receiver with its
# reassembly), and the box-to-workstation clock offset.
add_library(skincap_net_udp STATIC
  src/clock_offset.cpp
  src/stream_receiver.cpp
  src/udp_endpoint.cpp
  src/udp_publisher.cpp
  src/udp_receiver.cpp
)
target_include_directories(skincap_net_udp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_net_udp PUBLIC skincap_net_wire Boost::headers Threads::Threads)
skincap_component(skincap_net_udp)
