// Mesh files for `Geometry "mesh" "string filename" [...]`: Wavefront OBJ and PLY
// (ascii, binary little and big endian), with their normals and texture coordinates.
#pragma once
#include <list>
#include <memory>
#include <mutex>
#include <string>

#include "scene/scene_desc.h"

namespace inkray::scene {

// Loads a mesh in its own (object) space. Throws InkrayError (kExitIO for an
// unreadable file, kExitInvalidScene with file:line for malformed content).
// `shownName` is the name messages use (default: `path`).
Mesh loadMeshFile(const std::string& path, const std::string& shownName = "");

// The same from a file's bytes (the fuzzers' way in).
enum class MeshFormat { Obj, Ply };
Mesh parseMeshText(const std::string& data, MeshFormat format, const std::string& name);

// Loaded mesh files kept across frames and re-renders (owned by a render
// Session), keyed by the file's path, size and modification time: an unchanged
// file is read once. Holds the 16 most recently used meshes. Thread-safe.
class MeshFileCache {
public:
    // loadMeshFile through the cache.
    Mesh load(const std::string& path, const std::string& shownName = "");

private:
    struct Entry {
        std::string key;
        std::shared_ptr<const Mesh> mesh;
    };
    std::mutex mutex_;
    std::list<Entry> entries_;  // most recent first
};

}  // namespace inkray::scene
