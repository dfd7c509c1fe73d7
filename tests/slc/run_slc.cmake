# Runs one slc case: SLC, CASE, DIR, OUT. The input is DIR/CASE.sl (or CASE.slo);
# DIR/CASE.args holds extra arguments (default: -o OUT/CASE.slo). Compares the exit
# code, standard output and standard error with DIR/CASE.expect:
#   <code>\n--- stdout\n<text>--- stderr\n<text>
# With INKRAY_UPDATE_REFS=1 in the environment, writes the .expect file instead.
file(MAKE_DIRECTORY ${OUT})
set(input ${CASE}.sl)
if(EXISTS ${DIR}/${CASE}.slo)
  set(input ${CASE}.slo)
endif()
set(args -o ${OUT}/${CASE}.slo)
if(EXISTS ${DIR}/${CASE}.args)
  file(READ ${DIR}/${CASE}.args argtext)
  string(STRIP "${argtext}" argtext)
  separate_arguments(args UNIX_COMMAND "${argtext}")
endif()
file(REMOVE ${OUT}/${CASE}.slo)
# Under 4 GB of address space (ulimit -v 4000000) and 60 s, as hostile input is.
execute_process(COMMAND prlimit --as=4096000000 -- ${SLC} ${input} ${args}
  WORKING_DIRECTORY ${DIR} RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_VARIABLE out TIMEOUT 60)
# The bytecode version is a hash of the opcode table; listings name it, and the
# references do not depend on it.
string(REGEX REPLACE "# inkray bytecode [0-9a-f]+" "# inkray bytecode <version>" out "${out}")
set(actual "${rc}\n--- stdout\n${out}--- stderr\n${err}")
include(${CMAKE_CURRENT_LIST_DIR}/../expect.cmake)
compare_with_expect("${actual}")
if(NOT rc EQUAL 0 AND EXISTS ${OUT}/${CASE}.slo)
  message(FATAL_ERROR "${CASE}: failed, yet left ${OUT}/${CASE}.slo")
endif()
