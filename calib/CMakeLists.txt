# seamtrack::calib (DESIGN.md section 1). Filled in by its issue.
add_library(seamtrack_calib INTERFACE)
add_library(seamtrack::calib ALIAS seamtrack_calib)
target_include_directories(seamtrack_calib INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(seamtrack_calib INTERFACE seamtrack::core)
