# The shading-language compiler. Its front end and code generator are one library
# (inkray_slc_front); the bytecode format (inkray_bytecode) is the only part the
# renderer's VM shares with it.
add_library(inkray_bytecode STATIC bytecode/bytecode.cpp bytecode/transform.cpp)
target_include_directories(inkray_bytecode PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bytecode)
target_link_libraries(inkray_bytecode PUBLIC inkray_common ZLIB::ZLIB)

# The renderer sees only include/inkray/slc/compiler.h (through inkray_common):
# src/ is private to the compiler, its command, and the white-box tests and the
# fuzzer, which name it themselves.
add_library(inkray_slc_front STATIC
  src/diagnostics.cpp src/lexer.cpp src/preprocessor.cpp src/ast.cpp src/parser.cpp
  src/codegen.cpp src/builtins.cpp src/optimize.cpp src/compiler.cpp src/slc_api.cpp)
target_include_directories(inkray_slc_front PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(inkray_slc_front PUBLIC inkray_bytecode)

if(NOT INKRAY_FUZZ)
  add_executable(slc src/slc_main.cpp)
  target_link_libraries(slc PRIVATE inkray_slc_front CLI11::CLI11)
  target_include_directories(slc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
endif()
