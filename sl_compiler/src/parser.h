// Recursive-descent parser for the RenderMan Shading Language (RISpec 3.2
// appendix B), preprocessed tokens in, a Program out. On a syntax error it reports
// `file:line:col: error: ...`, skips to the next ';' or '}' (panic mode) and goes
// on, so one run reports several errors.
#pragma once
#include <vector>

#include "ast.h"
#include "lexer.h"

namespace inkray::sl {

// `caretIsPower`: stroke formulas (docs/strokes.md) read `a ^ b` as a power,
// binding tighter than `*` and to the right; shaders keep RSL's cross-product rank.
Program parse(const std::vector<Token>& tokens, Diagnostics& diags, bool caretIsPower = false);

}  // namespace inkray::sl
