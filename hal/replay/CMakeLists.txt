# SPDX-License-Identifier: Apache-2.0
# skincap_hal_replay: plays a take (core's TakeReader) through the Camera and Trigger interfaces.
add_library(skincap_hal_replay STATIC src/replay.cpp)
target_include_directories(skincap_hal_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_replay PUBLIC skincap_hal skincap_core_io)
skincap_component(skincap_hal_replay)
