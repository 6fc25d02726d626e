# SPDX-License-Identifier: Apache-2.0
# skincap_hal: the contract (include/skincap/hal/: camera, trigger, line and clock interfaces, the
# rig and the paired capture), the helpers backends share (include/skincap/hal/backend/,
# src/backend/), and one folder per backend. Builds on core (base, capture) only; a device backend adds its
# device library.
add_library(skincap_hal STATIC
  src/clock.cpp
  src/backend/buffer_pool.cpp
  src/backend/frame_queue.cpp
  src/backend/monotonic.cpp
  src/backend/pulse_scheduler.cpp
  src/backend/line_trigger.cpp
  src/stereo_rig.cpp
  src/paired_capture.cpp
)
target_include_directories(skincap_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal PUBLIC skincap_core_base skincap_core_capture Threads::Threads)
skincap_component(skincap_hal)

# Backends: one folder and one line each (README.md). Device backends go behind their option, e.g.
#   if(SKINCAP_WITH_LIBCAMERA) add_subdirectory(libcamera) endif()
add_subdirectory(sim)
add_subdirectory(replay)
# The panel: logic on the line interfaces, built with or without a device backend.
add_subdirectory(panel)
if(SKINCAP_WITH_LIBCAMERA)
  add_subdirectory(libcamera)
endif()
if(SKINCAP_WITH_GPIOD)
  add_subdirectory(gpiod)
endif()
# The box's board: both device backends.
if(SKINCAP_WITH_LIBCAMERA AND SKINCAP_WITH_GPIOD)
  add_subdirectory(device)
endif()
