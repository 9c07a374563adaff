omnilux_test(omnilux_core_tests
  SOURCES atomic_file_test.cpp exr_io_test.cpp result_test.cpp rotation_test.cpp strings_test.cpp
  LINKS omnilux::core OpenEXR::OpenEXR)
