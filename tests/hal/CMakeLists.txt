# SPDX-License-Identifier: Apache-2.0
# Tests of hal/.
skincap_test(test_hal_interfaces SOURCES test_hal_interfaces.cpp LIBS skincap_hal)
skincap_test(test_hal_sim SOURCES test_sim_trigger.cpp test_sim_camera.cpp test_sim_pipeline.cpp
             test_prerendered_source.cpp
             LIBS skincap_hal_sim)
# Writes and replays a small take: needs core's take format.
skincap_test(test_hal_replay SOURCES test_replay.cpp LIBS skincap_hal_replay skincap_hal_sim)
# The panel (hal/panel): press classification and LED patterns (pure), the button and LED threads
# on sim lines.
skincap_test(test_hal_panel SOURCES test_panel.cpp LIBS skincap_hal_panel skincap_hal_sim)
# The line trigger (hal's backend: the pulse scheduler and the trigger on lines) on sim lines.
skincap_test(test_hal_line_trigger SOURCES test_line_trigger.cpp LIBS skincap_hal skincap_hal_sim)
if(SKINCAP_WITH_GPIOD)
  # The gpiod trigger: its errors for missing gpio chips and lines.
  skincap_test(test_hal_gpiod SOURCES test_gpiod_trigger.cpp LIBS skincap_hal_gpiod skincap_hal_sim)
endif()
if(SKINCAP_WITH_LIBCAMERA)
  # Camera selection, and open() with no camera present (skipped where cameras are).
  skincap_test(test_hal_libcamera SOURCES test_libcamera_camera.cpp LIBS skincap_hal_libcamera)
  # skincap-camcheck without a camera: a non-zero exit naming what it looked for (skipped where
  # libcamera sees a camera, e.g. on the box).
  add_test(NAME libcamera_camcheck_no_camera
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/expect-failure.sh
                   "no camera with model 'imx296' found; libcamera sees 0 cameras"
                   ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:skincap-camcheck> --model imx296)
  set_tests_properties(libcamera_camcheck_no_camera PROPERTIES
                       SKIP_REGULAR_EXPRESSION "libcamera sees [1-9][0-9]* camera")
endif()
