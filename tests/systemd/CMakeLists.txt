# SPDX-License-Identifier: Apache-2.0
# Tests of systemd/ and the sd_notify test helper. PID 1 is not systemd here: units are checked
# offline (check-units.sh) and the notify protocol against a fake NOTIFY_SOCKET.
skincap_test(test_fake_notify_socket SOURCES test_fake_notify_socket.cpp LIBS PkgConfig::SYSTEMD)

if(NOT CMAKE_CROSSCOMPILING AND NOT SKINCAP_SANITIZE)
  # The unit files do not depend on the build: checked once, on the host tree.
  foreach(check verify security sysusers udev selftest)
    add_test(NAME systemd_${check}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-units.sh ${check} ${PROJECT_SOURCE_DIR}/systemd)
  endforeach()
endif()
