# skincap_hal: camera, trigger and clock interfaces and their sim backend. Builds on skincap_core.
# Filled in by the simulation issue.
