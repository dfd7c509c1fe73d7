// A position in an input file; every RIB token and request carries one so that
// diagnostics can say `file:line:col`.
#pragma once
#include <memory>
#include <string>

namespace inkray {

struct SourceLoc {
    std::shared_ptr<const std::string> file;  // shared: millions of tokens, few files
    int line = 0;
    int column = 0;

    std::string fileName() const { return file ? *file : std::string("<unknown>"); }
    std::string str() const {
        return fileName() + ":" + std::to_string(line) + ":" + std::to_string(column);
    }
};

}  // namespace inkray
