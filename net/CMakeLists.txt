# SPDX-License-Identifier: Apache-2.0
# skincap net, in three rooms (README.md): wire/ (the wire format and the stream recording, pure),
# udp/ (the Boost.Asio transport of the mesh stream), control/ (the control channel: its codec,
# pure, and its TCP client and server). The fuzz tree builds the pure parts only.
add_subdirectory(wire)
add_subdirectory(control)
if(NOT SKINCAP_FUZZ)
  add_subdirectory(udp)
endif()
