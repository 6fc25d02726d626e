# skincap_hal_gpiod: the trigger on a libgpiod 1.6 line (pulse train master or edge-timestamping
# slave) and the panel (push button, status LED). Only src/gpiod_lines.cpp includes gpiod.h; the
# scheduler, the panel and the sim lines build anywhere.
add_library(skincap_hal_gpiod STATIC
  src/gpiod_lines.cpp
  src/sim_lines.cpp
  src/pulse_scheduler.cpp
  src/gpiod_trigger.cpp
  src/panel.cpp
)
target_include_directories(skincap_hal_gpiod PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_gpiod PUBLIC skincap_hal PRIVATE PkgConfig::GPIOD)
skincap_component(skincap_hal_gpiod)
