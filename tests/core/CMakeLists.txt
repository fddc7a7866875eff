seamtrack_add_test(core_tests
  LABELS core
  SOURCES transform_test.cpp config_test.cpp sensor_model_test.cpp seam_test.cpp
  DEPS seamtrack::core opencv_calib3d)
