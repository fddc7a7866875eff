# seamtrack::net (DESIGN.md section 1). Filled in by its issue.
add_library(seamtrack_net INTERFACE)
add_library(seamtrack::net ALIAS seamtrack_net)
target_include_directories(seamtrack_net INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(seamtrack_net INTERFACE seamtrack::core)
