# vision_tests: stripe extraction, triangulation tables, segmentation, seam
# features, the pipeline and its accuracy on testdata/images (label vision).
# vision_noalloc_tests: the steady-state no-allocation proof; it replaces the
# global operator new, which ASan also replaces, hence label no_asan too.
file(GLOB vision_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(FILTER vision_test_sources EXCLUDE REGEX "noalloc_test\\.cpp$")
seamtrack_add_test(vision_tests
  LABELS vision
  SOURCES ${vision_test_sources} synthetic.cpp xrender.cpp
  DEPS seamtrack::vision seamtrack::sim opencv_imgcodecs
  TIMEOUT 600)

seamtrack_add_test(vision_noalloc_tests
  LABELS "vision;no_asan"
  SOURCES noalloc_test.cpp synthetic.cpp
  DEPS seamtrack::vision seamtrack::sim)
