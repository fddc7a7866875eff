# seamtrack::vision (DESIGN.md section 1). Filled in by its issue.
add_library(seamtrack_vision INTERFACE)
add_library(seamtrack::vision ALIAS seamtrack_vision)
target_include_directories(seamtrack_vision INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(seamtrack_vision INTERFACE seamtrack::core)
