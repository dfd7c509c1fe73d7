// Per-instance specialization, as OSL's runtime optimizer does it: a shader bound
// to an object knows its uniform parameters' values (what RIB gave, or the
// defaults), so a uniform `if` whose condition follows from them alone always takes
// the same side. The specialized program keeps only that side, and the derivative
// analysis runs again on what is left: registers that fed only a filterwidth() on
// the dropped side no longer carry their values at the neighbouring pixels. A
// shader with `"float autolod" [0]` then computes its noise on one plane, not three.
//
// Nothing else changes: no instruction is rewritten, folded or moved, so the
// specialized program computes the same bits as the general one.
#pragma once
#include <memory>
#include <vector>

#include "shading/vm/vm.h"

namespace inkray::vm {

// The program specialized for these bound values (ShaderInstance::bound), or
// `program` itself when no branch is decided by them. Instances whose values decide
// the same branches share one specialized program.
std::shared_ptr<const Program> specialize(const std::shared_ptr<const Program>& program,
                                          const std::vector<ShaderInstance::Bound>& bound);

// What specialization decides, for the cache and the tests: the uniform Ifs it
// resolves (code indices in the general program, and the side kept: 1 then, 0 else).
struct Specialization {
    std::vector<std::pair<uint32_t, uint8_t>> decided;
};
Specialization decideBranches(const Program& program, const std::vector<ShaderInstance::Bound>& bound);

}  // namespace inkray::vm
