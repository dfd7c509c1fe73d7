# The renderer: one static library (inkray_core) holding every stage of the data
# flow, and the `render` command on top of it.

# The built-in OCIO config is embedded in the binary.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/output/ocio/inkray.ocio INKRAY_OCIO_TEXT)
set(INKRAY_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(WRITE ${INKRAY_GEN_DIR}/output/ocio_builtin_config.h.in
  "// Generated from renderer/output/ocio/inkray.ocio\n#pragma once\nstatic const char kInkrayBuiltinOcioConfig[] = R\"ocio(@INKRAY_OCIO_TEXT@)ocio\";\n")
configure_file(${INKRAY_GEN_DIR}/output/ocio_builtin_config.h.in ${INKRAY_GEN_DIR}/output/ocio_builtin_config.h @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS output/ocio/inkray.ocio)
file(WRITE ${INKRAY_GEN_DIR}/version.h.in
  "#pragma once\nstatic const char kInkrayVersion[] = \"@PROJECT_VERSION@\";\n")
configure_file(${INKRAY_GEN_DIR}/version.h.in ${INKRAY_GEN_DIR}/version.h @ONLY)

add_library(inkray_rib STATIC
  util/diagnostics.cpp util/atomic_write.cpp util/confinement.cpp util/huge_page_malloc.cpp util/memory.cpp
  rib/tokenizer.cpp rib/params.cpp rib/parser.cpp rib/catrib.cpp)
target_include_directories(inkray_rib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${INKRAY_GEN_DIR})
target_link_libraries(inkray_rib PUBLIC inkray_common Imath::Imath ZLIB::ZLIB)

# The scene description and its builder: RIB to plain data (no Embree, no OIIO).
add_library(inkray_scene STATIC
  scene/tessellate.cpp scene/curves.cpp scene/blobby.cpp scene/nurbs.cpp scene/trim.cpp scene/mesh_io.cpp scene/subdiv.cpp scene/scene_builder.cpp)
target_link_libraries(inkray_scene PUBLIC inkray_rib inkray_osd TBB::tbb)
target_compile_definitions(inkray_scene PRIVATE INKRAY_SHADER_DIR="${PROJECT_SOURCE_DIR}/shaders")

# The shading-language VM: bytecode in, shaded points out (no Embree).
# vm.cpp runs programs and dispatches; each op family's handlers are in ops_*.cpp.
set(inkray_vm_sources shading/vm/vm.cpp shading/vm/ops_arith.cpp shading/vm/ops_geometry.cpp
  shading/vm/ops_matrix.cpp shading/vm/ops_colour.cpp shading/vm/ops_noise.cpp shading/vm/ops_texture.cpp
  shading/vm/ops_messages.cpp shading/vm/ops_lights.cpp shading/vm/ops_occlusion.cpp
  shading/vm/noise_batch.cpp shading/vm/specialize.cpp)
add_library(inkray_vm STATIC shading/shading_points.cpp ${inkray_vm_sources})
target_link_libraries(inkray_vm PUBLIC inkray_scene inkray_bytecode)
target_compile_definitions(inkray_vm PRIVATE INKRAY_VM_COMPUTED_GOTO=$<BOOL:${INKRAY_VM_COMPUTED_GOTO}>)
# Same floating-point results whichever loop (vector or scalar tail) a lane runs in.
set_source_files_properties(${inkray_vm_sources} PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")

# Object-space strokes: curvature fields and streamlines on meshes (issue 5).
add_library(inkray_strokes STATIC strokes/curvature.cpp strokes/field.cpp strokes/streamlines.cpp strokes/line_cache.cpp
  strokes/contours.cpp strokes/sections.cpp strokes/skeleton.cpp strokes/fluid.cpp)
target_link_libraries(inkray_strokes PUBLIC inkray_rib Eigen3::Eigen TBB::tbb)

if(INKRAY_FUZZ)
  return()  # the fuzz build needs only the front end, the scene builder and the VM
endif()

add_library(inkray_core STATIC
  accel/embree_scene.cpp
  shading/default_surface.cpp shading/sl_shading.cpp shading/testshade.cpp
  render/batch_kernels.cpp render/camera.cpp render/filter.cpp render/aov.cpp render/renderer.cpp render/passes/penink_pass.cpp render/passes/stroke_pass.cpp render/passes/section_layer.cpp render/passes/contouring.cpp render/passes/post_passes.cpp render/frames.cpp render/farm.cpp render/job.cpp output/stroke_draw.cpp live/live.cpp live/sketch.cpp
  output/color.cpp output/image_io.cpp output/image_diff.cpp output/oiio_loader.cpp)
target_link_libraries(inkray_core PUBLIC inkray_scene inkray_vm inkray_strokes inkray_slc_front embree TBB::tbb PkgConfig::OPENEXR PkgConfig::OCIO PkgConfig::CAIRO ${CMAKE_DL_LIBS})
# OpenImageIO only in a module the renderer opens on first use (output/oiio_backend.h):
# beside the executables, so every binary of the build finds it.
add_library(inkray_oiio MODULE oiio/backend.cpp)
target_include_directories(inkray_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(inkray_oiio PRIVATE PkgConfig::OIIO)
set_target_properties(inkray_oiio PROPERTIES PREFIX "lib" OUTPUT_NAME inkray_oiio LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_dependencies(inkray_core inkray_oiio)
# The batch kernels are cloned per ISA; no contraction keeps their results the same.
set_source_files_properties(render/batch_kernels.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
# The shipped shader library is the last folder on the default shader search path.
target_compile_definitions(inkray_core PRIVATE INKRAY_SHADER_DIR="${PROJECT_SOURCE_DIR}/shaders")

add_executable(render cmd/render_main.cpp)
target_link_libraries(render PRIVATE inkray_core CLI11::CLI11)
