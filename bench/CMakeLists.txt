# Every benchmark is one .cpp linked with the renderer; each knows where the
# benchmark scenes, the shared models and the source tree are.
foreach(name render_bench vm_bench tone_bench field_bench flicker_bench fidelity_bench sections_bench peer_bench scale_bench
             occlusion_bench)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE inkray_core CLI11::CLI11 PkgConfig::OIIO)  # some write their PNGs directly
  target_compile_definitions(${name} PRIVATE INKRAY_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                             INKRAY_SHARED_DIR="${INKRAY_SHARED_DIR}" INKRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
