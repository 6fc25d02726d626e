# SPDX-License-Identifier: Apache-2.0
# skincap_hal_gpiod: the libgpiod 1.6 transport (hal's line interfaces on real lines) and
# GpiodTrigger, hal's LineTrigger (pulse train master or edge-timestamping slave) on the lines it
# opens. Only src/gpiod_lines.cpp includes gpiod.h.
add_library(skincap_hal_gpiod STATIC
  src/gpiod_lines.cpp
  src/gpiod_trigger.cpp
)
target_include_directories(skincap_hal_gpiod PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_gpiod PUBLIC skincap_hal PRIVATE PkgConfig::GPIOD)
skincap_component(skincap_hal_gpiod)
