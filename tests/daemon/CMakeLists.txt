omnilux_test(omnilux_daemon_tests
  SOURCES cli_test.cpp
  LINKS omnilux::daemon)
