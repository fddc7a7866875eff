# render_bench: the renderer's speed figures (512 x 256 frame with noise, static
# and with rolling readout) on one core: `taskset -c 0 build/<dir>/bench/render_bench`.
seamtrack_add_executable(render_bench
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/render_bench.cpp
  DEPS seamtrack::sim seamtrack::core benchmark::benchmark)
target_compile_definitions(render_bench PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
