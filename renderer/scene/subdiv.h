// SubdivisionMesh "catmull-clark" through OpenSubdiv: uniform refinement, then the
// vertices projected to the limit surface with limit normals.
#pragma once
#include <string>
#include <vector>

#include "rib/params.h"
#include "scene/scene_desc.h"

namespace inkray::scene {

Mesh subdivideMesh(const SourceLoc& loc, const std::string& scheme, const std::vector<int>& nverts,
                   const std::vector<int>& verts, const std::vector<std::string>& tags,
                   const std::vector<int>& nargs, const std::vector<int>& intargs,
                   const std::vector<float>& floatargs, const rib::ParamList& params, int level);

}  // namespace inkray::scene
