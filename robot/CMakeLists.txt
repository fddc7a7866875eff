# seamtrack::robot (DESIGN.md section 1). Filled in by its issue.
add_library(seamtrack_robot INTERFACE)
add_library(seamtrack::robot ALIAS seamtrack_robot)
target_include_directories(seamtrack_robot INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(seamtrack_robot INTERFACE seamtrack::core)
