omnilux_test(omnilux_bench_tests
  SOURCES bench_test.cpp
  LINKS omnilux::bench)
