# Google Benchmark executables, outside ctest (speed is measured, never
# asserted). Each part describes its benchmarks in bench/<part>.cmake;
# bench/run builds them and prints the figures the issues ask for.
file(GLOB bench_parts CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part IN LISTS bench_parts)
  include(${part})
endforeach()
