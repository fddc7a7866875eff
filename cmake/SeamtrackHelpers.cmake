# Helpers every part of seamtrack uses, so that all targets share one set of
# warnings, one layout and one way of registering tests.

# Strict warnings, as errors, on the project's own code only (dependencies come
# in as SYSTEM include directories through their imported targets).
function(seamtrack_target_defaults target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
    -Wcast-align -Wformat=2 -Wimplicit-fallthrough -Wmissing-declarations)
  # Warnings are errors in the gcc builds; the fuzz build (clang) warns only.
  if(NOT SEAMTRACK_FUZZ)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(SEAMTRACK_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# seamtrack_add_library(<part> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# Creates target seamtrack_<part> with alias seamtrack::<part>; public headers
# live in <part>/include/seamtrack/<part>/, sources in <part>/src/.
function(seamtrack_add_library part)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    # A part with no sources yet is a header-only interface library.
    add_library(seamtrack_${part} INTERFACE)
    add_library(seamtrack::${part} ALIAS seamtrack_${part})
    target_include_directories(seamtrack_${part} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(seamtrack_${part} INTERFACE ${ARG_PUBLIC_DEPS})
    return()
  endif()
  add_library(seamtrack_${part} STATIC ${ARG_SOURCES})
  add_library(seamtrack::${part} ALIAS seamtrack_${part})
  target_include_directories(seamtrack_${part} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(seamtrack_${part} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(seamtrack_${part} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  seamtrack_target_defaults(seamtrack_${part})
endfunction()

# seamtrack_add_executable(<name> SOURCES ... [DEPS ...])
function(seamtrack_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  seamtrack_target_defaults(${name})
endfunction()

# seamtrack_add_test(<name> LABELS ... SOURCES ... [DEPS ...] [NO_MAIN] [TIMEOUT s]
#                    [RESOURCE_LOCK name])
# One GoogleTest executable per module; ctest discovers its tests and gives
# each the labels, so `ctest -L vision` and `ctest -j` work.
function(seamtrack_add_test name)
  cmake_parse_arguments(ARG "NO_MAIN" "TIMEOUT;RESOURCE_LOCK" "LABELS;SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  if(ARG_NO_MAIN)
    target_link_libraries(${name} PRIVATE GTest::gtest GTest::gmock ${ARG_DEPS})
  else()
    target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock ${ARG_DEPS})
  endif()
  target_compile_definitions(${name} PRIVATE
    SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SEAMTRACK_BINARY_DIR="${PROJECT_BINARY_DIR}")
  seamtrack_target_defaults(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(CMAKE_CROSSCOMPILING_EMULATOR)
    # Under qemu-user the tests run about 7 times slower (more on a loaded
    # machine): the 10,000-trigger daemon test took more than 300 s there.
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * 10")
  endif()
  # RESOURCE_LOCK: tests of this executable never run at the same time as
  # other tests that hold the same lock (a fixed port, say), whatever ctest -j.
  set(extra_properties)
  if(ARG_RESOURCE_LOCK)
    set(extra_properties RESOURCE_LOCK ${ARG_RESOURCE_LOCK})
  endif()
  include(GoogleTest)
  gtest_discover_tests(${name}
    DISCOVERY_TIMEOUT 60
    TEST_LIST ${name}_TESTS
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} ${extra_properties})
  # The labels are set by a ctest script that runs after the discovery's own:
  # gtest_discover_tests(PROPERTIES LABELS "a;b") keeps only the first label
  # in CMake 3.25, and CI depends on the others (aravis, netns, no_asan).
  set(labels_script "${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake")
  file(WRITE "${labels_script}"
    "if(${name}_TESTS)\n"
    "  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${ARG_LABELS}\")\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${labels_script}")
endfunction()
