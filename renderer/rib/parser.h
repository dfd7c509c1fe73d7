// RIB parser: tokens -> type-checked calls on a RibTarget.
//
// The parser owns the declaration table (Declare is global in RenderMan) and checks
// that Begin/End blocks balance within each file. Fatal problems throw InkrayError
// with exit code 3 and the location of the offending token.
#pragma once
#include <string>
#include <vector>

#include "rib/params.h"
#include "rib/rib_target.h"
#include "rib/tokenizer.h"

namespace inkray::rib {

// Deepest Begin/End nesting accepted; real scenes stay far below it.
constexpr int kMaxNesting = 10000;

class Parser {
public:
    Parser(RibTarget& target, DeclarationTable& declarations);

    // Parses a file ("-" is stdin); gzip-compressed input is read transparently.
    void parseFile(const std::string& path);
    void parseString(const std::string& text, const std::string& fileName);
    // Whether to call target.endOfInput() at the end (true for the top-level file).
    void setTopLevel(bool top) { topLevel_ = top; }

private:
    struct Arg;
    struct Request;
    void run(Tokenizer& tok);
    void dispatch(Request& r);
    ParamList readParams(Request& r);
    void pushBlock(const std::string& kind, const Loc& loc);
    void popBlock(const std::string& kind, const std::string& request, const Loc& loc);

    RibTarget& target_;
    DeclarationTable& decls_;
    bool topLevel_ = true;
    struct Block {
        std::string kind;
        Loc loc;
    };
    std::vector<Block> blocks_;
};

}  // namespace inkray::rib
