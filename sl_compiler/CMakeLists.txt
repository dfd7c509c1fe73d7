# The shading-language compiler's front end (its own library: the renderer only
# ever sees the bytecode). This milestone: diagnostics, lexer, preprocessor.
add_library(inkray_slc_front STATIC src/diagnostics.cpp src/lexer.cpp src/preprocessor.cpp src/ast.cpp src/parser.cpp)
target_include_directories(inkray_slc_front PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
