# Unit tests (label "unit", also run under ASan/UBSan), CLI and bad-input tests
# ("cli"), and image-diff render cases ("render").
add_executable(unit_tests
  unit/test_rib.cpp unit/test_scene.cpp unit/test_render.cpp unit/test_output.cpp unit/test_sl_front.cpp unit/test_sl.cpp unit/test_penink.cpp unit/test_strokes.cpp unit/test_stroke_pass.cpp unit/test_batch.cpp unit/test_fidelity.cpp unit/test_contours.cpp unit/test_sections.cpp unit/test_skeleton.cpp unit/test_contouring.cpp unit/test_fluid.cpp unit/test_bench.cpp)
target_link_libraries(unit_tests PRIVATE inkray_core inkray_slc_front GTest::gtest_main PkgConfig::OIIO)  # tests inspect files with OIIO
target_include_directories(unit_tests PRIVATE ${PROJECT_SOURCE_DIR}/bench
  ${PROJECT_SOURCE_DIR}/sl_compiler/src)  # white-box tests of the compiler's front end
target_compile_definitions(unit_tests PRIVATE INKRAY_SHARED_DIR="${INKRAY_SHARED_DIR}" INKRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The project's scenes read models from ../shared and archives from scenes/: the
# tests allow those folders, as a user would with --allow-path (docs/cli.md).
set(INKRAY_TEST_ALLOW "INKRAY_ALLOW_PATH=${PROJECT_SOURCE_DIR}/scenes:${PROJECT_SOURCE_DIR}/bench:${INKRAY_SHARED_DIR}/models")
include(GoogleTest)
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60 ENVIRONMENT "${INKRAY_TEST_ALLOW}")

set(RENDER_BIN $<TARGET_FILE:render>)

# Bad input: each tests/bad/<case>.rib has <case>.expect: the exit code on the first
# line, the exact standard error after it.
file(GLOB BAD_CASES ${CMAKE_CURRENT_SOURCE_DIR}/bad/*.rib)
foreach(rib ${BAD_CASES})
  get_filename_component(name ${rib} NAME_WE)
  add_test(NAME bad.${name}
    COMMAND ${CMAKE_COMMAND} -DRENDER=${RENDER_BIN} -DCASE=${name} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/bad
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/bad-out -P ${CMAKE_CURRENT_SOURCE_DIR}/bad/run_bad.cmake)
  # (Confinement cases see only what their own .args allow.)
  set_tests_properties(bad.${name} PROPERTIES LABELS cli
                       ENVIRONMENT "INKRAY_CACHE=${CMAKE_CURRENT_BINARY_DIR}/stroke-cache;INKRAY_ALLOW_PATH=")
endforeach()

# Image-diff cases: tests/render/<case>/scene.rib, ref/*.exr, diff.txt thresholds.
file(GLOB RENDER_CASES LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/render/*)
foreach(dir ${RENDER_CASES})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/scene.rib)
    get_filename_component(name ${dir} NAME)
    add_test(NAME render.${name}
      COMMAND ${CMAKE_COMMAND} -DRENDER=${RENDER_BIN} -DCASE_DIR=${dir}
              -DOUT=${CMAKE_CURRENT_BINARY_DIR}/render-out/${name} -P ${CMAKE_CURRENT_SOURCE_DIR}/render/run_case.cmake)
    # Stroke layers cache their lines in the build tree, not in the user's cache.
    set_tests_properties(render.${name} PROPERTIES LABELS render
                         ENVIRONMENT "INKRAY_CACHE=${CMAKE_CURRENT_BINARY_DIR}/stroke-cache;${INKRAY_TEST_ALLOW}")
  endif()
endforeach()

# Command-line behaviour.
add_test(NAME cli.suite COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.sh ${RENDER_BIN}
         ${CMAKE_CURRENT_BINARY_DIR}/cli-out ${INKRAY_SHARED_DIR})
set_tests_properties(cli.suite PROPERTIES LABELS cli ENVIRONMENT "${INKRAY_TEST_ALLOW}")

# The benchmarks' command lines: usage, bad arguments and errors, never terminate().
if(INKRAY_BENCH)
  add_test(NAME bench.cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_cli_test.sh $<TARGET_FILE_DIR:render_bench>)
  set_tests_properties(bench.cli PROPERTIES LABELS cli)
endif()

# The live preview page end to end in headless Chromium (render --watch --serve):
# edit, break and fix a shader with the page open (docs/live.md).
find_program(PYTHON3 python3)
add_test(NAME live.chromium COMMAND ${PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/live/live_test.py ${RENDER_BIN}
         ${CMAKE_CURRENT_BINARY_DIR}/live-out)
set_tests_properties(live.chromium PROPERTIES LABELS "live;cli" TIMEOUT 180 ENVIRONMENT "${INKRAY_TEST_ALLOW}")
# Sketching an axis and a ROI over the bunny on the live page, with the mouse (docs/contouring.md).
add_test(NAME live.sketch COMMAND ${PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/live/sketch_test.py ${RENDER_BIN}
         ${CMAKE_CURRENT_BINARY_DIR}/sketch-out ${INKRAY_SHARED_DIR})
set_tests_properties(live.sketch PROPERTIES LABELS "live;cli" TIMEOUT 240 ENVIRONMENT "${INKRAY_TEST_ALLOW}")

# A real one-node Slurm (munged, slurmctld, slurmd) in a network namespace: a
# 6-frame array job through `render submit --slurm --wait` (docs/farm.md).
add_test(NAME farm.slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/farm/slurm_test.sh ${RENDER_BIN}
         ${CMAKE_CURRENT_BINARY_DIR}/farm-out)
set_tests_properties(farm.slurm PROPERTIES LABELS "farm;cli" TIMEOUT 300 ENVIRONMENT "${INKRAY_TEST_ALLOW}")

# The shading-language compiler's command line: each tests/slc/<case>.expect names a
# case (input <case>.sl or <case>.slo, arguments in <case>.args): exit code, exact
# standard output (--disasm listings) and standard error.
file(GLOB SLC_CASES ${CMAKE_CURRENT_SOURCE_DIR}/slc/*.expect)
foreach(expect ${SLC_CASES})
  get_filename_component(name ${expect} NAME_WE)
  add_test(NAME slc.${name}
    COMMAND ${CMAKE_COMMAND} -DSLC=$<TARGET_FILE:slc> -DCASE=${name} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/slc
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/slc-out -P ${CMAKE_CURRENT_SOURCE_DIR}/slc/run_slc.cmake)
  set_tests_properties(slc.${name} PROPERTIES LABELS cli)
endforeach()
