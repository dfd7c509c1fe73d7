// Mesh files for `Geometry "mesh" "string filename" [...]`: Wavefront OBJ and PLY
// (ascii, binary little and big endian), with their normals and texture coordinates.
#pragma once
#include <string>

#include "scene/scene_desc.h"

namespace inkray::scene {

// Loads a mesh in its own (object) space. Throws InkrayError (kExitIO for an
// unreadable file, kExitInvalidScene with file:line for malformed content).
// `shownName` is the name messages use (default: `path`).
Mesh loadMeshFile(const std::string& path, const std::string& shownName = "");

// The same, through a process-wide cache keyed by the file's path, size and
// modification time (frames of a batch, a re-render after an edit): an unchanged
// file is read once. Holds the 16 most recently used meshes.
Mesh loadMeshFileCached(const std::string& path, const std::string& shownName = "");

}  // namespace inkray::scene
