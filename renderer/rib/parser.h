// RIB parser: tokens -> type-checked calls on a RibTarget.
//
// The parser owns the declaration table (Declare is global in RenderMan) and checks
// that Begin/End blocks balance within each file. Fatal problems throw InkrayError
// with exit code 3 and the location of the offending token.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "rib/params.h"
#include "rib/rib_target.h"
#include "rib/tokenizer.h"
#include "util/diagnostics.h"

namespace inkray::rib {

// Deepest Begin/End nesting accepted; real scenes stay far below it.
constexpr int kMaxNesting = 10000;

// Animation batches (docs/animation.md): which FrameBegin blocks to run, and what
// to do when one fails. Shared by a file's parser and the parsers of the archives
// it reads, so a skip that starts inside an archive continues after it.
struct FrameControl {
    // FrameBegin n runs when this says so (unset: every frame). A frame not run
    // is read to its FrameEnd without calling the target (Declare still applies).
    std::function<bool(int frame)> wanted;
    // A request inside a frame threw: called with the frame number and the error
    // (unset: the error propagates). The parser then calls target.abandonFrame and
    // reads on to the frame's FrameEnd. Rethrowing stops the batch (--fail-fast).
    std::function<void(int frame, const InkrayError& error)> failed;
    // Parser state.
    int currentFrame = 0;
    bool skipping = false;
    int skipDepth = 0;  // FrameBegin blocks opened while skipping
};

class Parser {
public:
    Parser(RibTarget& target, DeclarationTable& declarations);

    // Parses a file ("-" is stdin) as it reads it; gzip-compressed input is inflated
    // transparently. A file larger than the cap (as read) is an error where it passes it.
    void parseFile(const std::string& path);
    void setMaxInputBytes(uint64_t bytes) { maxInputBytes_ = bytes; }
    void parseString(const std::string& text, const std::string& fileName);
    // Whether to call target.endOfInput() at the end (true for the top-level file).
    void setTopLevel(bool top) { topLevel_ = top; }
    void setFrameControl(FrameControl* c) { frames_ = c; }
    // Where warnings go (null: a reporter of the parser's own, on stderr).
    void setDiagnostics(Diagnostics* d) { diag_ = d ? d : &ownDiag_; }

private:
    struct Arg;
    struct Request;
    void run(Tokenizer& tok);
    void dispatch(Request& r);
    void dispatchChecked(Request& r);
    static int pointCount(Request& r, const ParamList& pl);
    ParamList readParams(Request& r);
    void pushBlock(const std::string& kind, const Loc& loc);
    void popBlock(const std::string& kind, const std::string& request, const Loc& loc);

    RibTarget& target_;
    uint64_t maxInputBytes_ = kDefaultMaxRibBytes;
    DeclarationTable& decls_;
    bool topLevel_ = true;
    FrameControl* frames_ = nullptr;
    Diagnostics ownDiag_;
    Diagnostics* diag_ = &ownDiag_;
    // Skips `r` while inside a frame that is not run; true when it was skipped.
    bool skipRequest(Request& r);
    struct Block {
        std::string kind;
        Loc loc;
    };
    std::vector<Block> blocks_;
};

}  // namespace inkray::rib
