add_executable(render_bench render_bench.cpp)
target_link_libraries(render_bench PRIVATE inkray_core)
target_compile_definitions(render_bench PRIVATE INKRAY_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

add_executable(vm_bench vm_bench.cpp)
target_link_libraries(vm_bench PRIVATE inkray_core)
target_compile_definitions(vm_bench PRIVATE INKRAY_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

add_executable(tone_bench tone_bench.cpp)
target_link_libraries(tone_bench PRIVATE inkray_core)

add_executable(field_bench field_bench.cpp)
target_link_libraries(field_bench PRIVATE inkray_core)
target_compile_definitions(field_bench PRIVATE INKRAY_SHARED_DIR="${INKRAY_SHARED_DIR}")

add_executable(flicker_bench flicker_bench.cpp)
target_link_libraries(flicker_bench PRIVATE inkray_core)
target_compile_definitions(flicker_bench PRIVATE INKRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
