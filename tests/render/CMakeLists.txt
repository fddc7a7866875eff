seamtrack_add_test(render_tests
  LABELS render vision
  SOURCES render_test.cpp
  DEPS seamtrack::sim seamtrack::core opencv_imgcodecs)
