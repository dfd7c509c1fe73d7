// What a scene may touch (docs/cli.md, "What a scene can touch"). A scene is
// untrusted input: it may read only under its read roots (the top-level scene's
// folder, the project's shader library and the folders the command line allows)
// and write only under its write roots (the current folder and the folders the
// command line allows). Paths are compared after resolving "..", "." and symbolic
// links, so neither escapes; a path is checked before the file is opened.
#pragma once
#include <string>
#include <vector>

namespace inkray {

// The entries of a colon-separated folder list ($INKRAY_ALLOW_PATH, a search
// path), empty ones skipped.
std::vector<std::string> splitPathList(const std::string& list);

// `p` made absolute, with "..", "." and symbolic links resolved as far as the
// path exists (std::filesystem::weakly_canonical).
std::string canonicalPath(const std::string& p);

// Whether canonical `path` is `root` or inside it.
bool isUnderRoot(const std::string& path, const std::string& root);

struct PathRoots {
    std::vector<std::string> dirs;  // canonical folders

    // Adds a folder (made canonical); repeats are ignored.
    void add(const std::string& dir);
    // Whether `path` (any form) is inside one of the folders.
    bool contains(const std::string& path) const;
};

// Why a scene may not write `name` (empty: it may). A relative name that stays
// below the current folder is always allowed; otherwise the file must be under one
// of `allowed` (the --allow-path folders; the current folder is one of them).
std::string whyWriteRefused(const std::string& name, const PathRoots& allowed);

// The folders the command line allows, as a scene's diagnostics name them.
extern const char* const kRootsAdvice;

// File names whose text a diagnostic may quote: RIB and shader sources. Other
// files (images, meshes, anything a scene names as an archive or include) are
// read as data and their content never appears in a message.
bool isRibFileName(const std::string& name);
bool isShaderSourceName(const std::string& name);

}  // namespace inkray
