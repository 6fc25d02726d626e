# SPDX-License-Identifier: Apache-2.0
# Tests mirror the components. Each test executable links only the component it tests.
#   skincap_test(<name> SOURCES ... LIBS ... [LABELS heavy ...])
# `heavy`: minutes under qemu's emulation; left out of the aarch64 test preset (README, "Tests").
set(SKINCAP_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The shared/ folder beside the checkout")

function(skincap_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SKINCAP_SHARED_DIR="${SKINCAP_SHARED_DIR}" SKINCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  skincap_component(${name})
  gtest_discover_tests(${name}
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 120
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    PROPERTIES LABELS "${T_LABELS}")
endfunction()

add_subdirectory(core)
add_subdirectory(hal)
add_subdirectory(net)
add_subdirectory(firmware)
add_subdirectory(tools)
add_subdirectory(systemd)

if(NOT CMAKE_CROSSCOMPILING AND NOT SKINCAP_SANITIZE)
  # Build-system checks: run once, on the host tree.
  add_test(NAME layering COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-layering.sh)
  # ... and it fails on includes against the rules, on a copy of the tree.
  add_test(NAME layering_rejects_wrong_includes
           COMMAND ${PROJECT_SOURCE_DIR}/tests/check-layering-rejects.sh ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/layering-rejects)
  foreach(dep "OpenCV;libopencv-dev" "Eigen3;libeigen3-dev" "CLI11;libcli11-dev" "yaml-cpp;libyaml-cpp-dev"
              "GTest;libgtest-dev libgmock-dev" "benchmark;libbenchmark-dev" "Boost;libboost-dev"
              "nlohmann_json;nlohmann-json3-dev")
    list(GET dep 0 name)
    list(GET dep 1 deb)
    add_test(NAME missing_dependency_${name}
             COMMAND ${PROJECT_SOURCE_DIR}/tests/check-missing-dependency.sh ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/missing-${name} ${name} ${deb})
  endforeach()
endif()
