# libFuzzer targets; configure with clang and -DINKRAY_FUZZ=ON (scripts/test.sh does).
add_executable(rib_fuzz rib_fuzz.cpp)
target_link_libraries(rib_fuzz PRIVATE inkray_rib)
target_link_options(rib_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)

add_executable(scene_fuzz scene_fuzz.cpp)
target_link_libraries(scene_fuzz PRIVATE inkray_scene)
target_link_options(scene_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)

add_executable(sl_fuzz sl_fuzz.cpp)
target_link_libraries(sl_fuzz PRIVATE inkray_slc_front)
target_include_directories(sl_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/sl_compiler/src)
target_link_options(sl_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)

add_executable(vm_fuzz vm_fuzz.cpp)
target_link_libraries(vm_fuzz PRIVATE inkray_vm)
target_link_options(vm_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)

add_executable(mesh_fuzz mesh_fuzz.cpp)
target_link_libraries(mesh_fuzz PRIVATE inkray_scene)
target_link_options(mesh_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)

add_executable(http_fuzz http_fuzz.cpp)
target_include_directories(http_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/renderer)
target_link_options(http_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
