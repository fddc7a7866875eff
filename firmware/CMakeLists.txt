# seamtrack::firmware (DESIGN.md section 1). Filled in by its issue.
add_library(seamtrack_firmware INTERFACE)
add_library(seamtrack::firmware ALIAS seamtrack_firmware)
target_include_directories(seamtrack_firmware INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(seamtrack_firmware INTERFACE seamtrack::core)
