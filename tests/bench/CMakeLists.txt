omnilux_test(omnilux_bench_tests
  SOURCES bench_test.cpp scene_goals_test.cpp
  LINKS omnilux::bench)
