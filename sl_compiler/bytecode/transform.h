// Rewrites of a module that the compiler and the renderer both make: the compiler
// when it finishes a shader, the renderer when it specializes a shader instance for
// its bound parameters (renderer/shading/vm/specialize.h). One definition each, so a
// specialized instance carries exactly the derivatives the compiler would have given
// the same code.
#pragma once
#include "bytecode.h"

namespace inkray::slo {

// Drops the Nop instructions, moving jump targets, parameter defaults and the main
// range to the instructions that follow them.
void compactCode(Module& m);

// Registers whose derivatives something asks for (Du, Dv, Deriv, filterwidth, area,
// calculatenormal, texture coordinates), and everything they are computed from:
// those carry their values at the neighbouring pixels too (Symbol::derivs).
void markDerivatives(Module& m);

}  // namespace inkray::slo
