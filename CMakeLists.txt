# SPDX-License-Identifier: Apache-2.0
cmake_minimum_required(VERSION 3.25)
project(skincap VERSION 0.1.0 DESCRIPTION "Stereo capture of skin motion with calibrated fabrics" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SKINCAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SKINCAP_BUILD_BENCH "Build the Google Benchmark programs (run on demand)" ON)
option(SKINCAP_WITH_LIBCAMERA "Build the libcamera camera backend" ON)
option(SKINCAP_WITH_GPIOD "Build the libgpiod backend (the trigger and the panel on real GPIO lines)" ON)
option(SKINCAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SKINCAP_FUZZ "Build only the libFuzzer targets (clang; the `fuzz` preset)" OFF)
# Tests that take minutes under qemu's emulation of SIMD code are labelled `heavy`; the aarch64 test
# preset leaves them out (README, "Tests").

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(SkincapDeps)
include(SkincapWarnings)

if(SKINCAP_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
endif()

# One way only: core <- hal, net <- firmware, tools. Each target links just what it may use.
if(SKINCAP_FUZZ)
  # The fuzz tree (clang, -fsanitize=fuzzer) builds the parsers and their fuzz targets only.
  enable_testing()
  add_subdirectory(core)
  add_subdirectory(net)
  add_subdirectory(firmware)  # its configuration parser only
  add_subdirectory(tests/fuzz)
  return()
endif()

add_subdirectory(core)
add_subdirectory(hal)
add_subdirectory(net)
add_subdirectory(firmware)
add_subdirectory(tools)
if(SKINCAP_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(SKINCAP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
