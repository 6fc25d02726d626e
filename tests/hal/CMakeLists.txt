# Tests of hal/.
skincap_test(test_hal_interfaces SOURCES test_hal_interfaces.cpp LIBS skincap_hal)
skincap_test(test_hal_sim SOURCES test_sim_trigger.cpp test_sim_camera.cpp test_sim_pipeline.cpp
             LIBS skincap_hal_sim)
# Writes and replays a small take: needs core's take format.
skincap_test(test_hal_replay SOURCES test_replay.cpp LIBS skincap_hal_replay skincap_hal_sim)
