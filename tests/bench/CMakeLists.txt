omnilux_test(omnilux_bench_tests
  SOURCES bench_test.cpp daemon_bench_test.cpp scene_goals_test.cpp
  LINKS omnilux::bench)

# The hard-case matrix, one test per scene file: a scene's sim, build and truth take a
# minute or two (twice that for a scene whose light clips, calibrated first).
omnilux_test(omnilux_scene_matrix_tests
  SOURCES scene_matrix_test.cpp
  LINKS omnilux::bench
  TIMEOUT 1200
  LABELS end-to-end)
