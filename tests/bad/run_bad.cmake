# Runs one bad-input case: RENDER, CASE, DIR, OUT. Compares the exit code and the
# exact standard error with DIR/CASE.expect (first line: code; then the text).
# Exit 1 ("rendered with errors") writes the image; codes 2 and up must leave none.
# With INKRAY_UPDATE_REFS=1 in the environment, writes the .expect file instead.
file(MAKE_DIRECTORY ${OUT})
set(args -o ${OUT}/${CASE}.exr)
if(EXISTS ${DIR}/${CASE}.args)
  file(READ ${DIR}/${CASE}.args argtext)
  string(STRIP "${argtext}" argtext)
  string(REPLACE "%OUT%" "${OUT}" argtext "${argtext}")  # the case's output folder
  separate_arguments(args UNIX_COMMAND "${argtext}")
endif()
# Hostile input runs as it would on a shared machine: at most 4 GB of address space
# (ulimit -v 4000000) and 60 s.
execute_process(COMMAND prlimit --as=4096000000 -- ${RENDER} ${CASE}.rib ${args}
  WORKING_DIRECTORY ${DIR} RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_VARIABLE out TIMEOUT 60)
set(actual "${rc}\n${err}")
include(${CMAKE_CURRENT_LIST_DIR}/../expect.cmake)
compare_with_expect("${actual}")
if(rc GREATER 1 AND EXISTS ${OUT}/${CASE}.exr)
  message(FATAL_ERROR "${CASE}: failed (exit ${rc}), yet left ${OUT}/${CASE}.exr")
endif()
