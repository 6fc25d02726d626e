skincap_test(test_core_result SOURCES test_result.cpp LIBS skincap_core)
