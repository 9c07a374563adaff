omnilux_test(omnilux_core_tests
  SOURCES result_test.cpp strings_test.cpp
  LINKS omnilux::core)
