omnilux_test(omnilux_render_tests
  SOURCES embree_scene_test.cpp
  LINKS omnilux::render)
