# SPDX-License-Identifier: Apache-2.0
# Tests of net/.
# Simulated 800-vertex sequences (the scene's ground truth per frame): minutes under qemu, hence heavy.
skincap_test(test_net_wire SOURCES test_wire.cpp LIBS skincap_net_wire skincap_core_sim LABELS heavy)

# The Wireshark dissector (tools/wireshark/skincap.lua) read by tshark from a capture of real
# encoded datagrams; skipped (exit 77) where tshark is missing.
add_executable(wire_capture_writer wire_capture_writer.cpp)
target_link_libraries(wire_capture_writer PRIVATE skincap_net_wire skincap_core_sim)
skincap_component(wire_capture_writer)
# A cross build runs the writer through its emulator (the script runs tshark, a host program).
string(REPLACE ";" " " writer_emulator "${CMAKE_CROSSCOMPILING_EMULATOR}")
add_test(NAME net_wire_dissector
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_wire_dissector.sh
                 "${writer_emulator} $<TARGET_FILE:wire_capture_writer>"
                 ${PROJECT_SOURCE_DIR}/tools/wireshark/skincap.lua ${CMAKE_CURRENT_BINARY_DIR}/dissector)
set_tests_properties(net_wire_dissector PROPERTIES SKIP_RETURN_CODE 77)

# The UDP transport over real sockets on 127.0.0.1 (a lossy relay in the test), the stream
# recording and the clock offset estimator.
skincap_test(test_net_udp SOURCES test_udp.cpp LIBS skincap_net_udp)

# The control channel (docs/control-protocol.md): the codec and the key file; then server and
# client over real TCP on 127.0.0.1 (raw sockets and fake boxes for what each end must refuse).
skincap_test(test_net_control SOURCES test_control.cpp LIBS skincap_net_control_codec PkgConfig::SODIUM)
skincap_test(test_net_control_server SOURCES test_control_server.cpp
             LIBS skincap_net_control Threads::Threads)
