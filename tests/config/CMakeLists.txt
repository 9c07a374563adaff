omnilux_test(omnilux_config_tests
  SOURCES config_test.cpp reference_test.cpp replay_options_test.cpp
  LINKS omnilux::config)
