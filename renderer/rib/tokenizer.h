// ASCII RIB tokenizer. Input may be gzip-compressed (read transparently by zlib).
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "inkray/source_loc.h"

namespace inkray::rib {

enum class TokenKind { Request, String, Number, ArrayOpen, ArrayClose, End };

struct Token {
    TokenKind kind = TokenKind::End;
    std::string text;     // request name or string contents
    double number = 0.0;  // for Number
    bool isInteger = false;
    SourceLoc loc;
};

// Reads its input a window at a time: a whole file is never held in memory, and a
// gzip-compressed file is inflated as it is read.
class Tokenizer {
public:
    // Reads up to `capacity` bytes into `dst`; 0 at the end. Throws on errors.
    using Source = std::function<size_t(char* dst, size_t capacity)>;
    Tokenizer(std::string text, std::shared_ptr<const std::string> fileName);
    // From a source, stopping with an error once more than maxBytes were read.
    Tokenizer(Source source, std::shared_ptr<const std::string> fileName, uint64_t maxBytes);
    Token next();
    const Token& peek();

private:
    Token lex();
    SourceLoc here() const { return SourceLoc{file_, line_, col_}; }
    // True when a byte is available at pos_ (refilling the window from the source).
    bool more() { return pos_ < text_.size() || refill(); }
    bool refill();
    char cur() const { return text_[pos_]; }
    char get();
    std::string text_;  // the window: the bytes not yet read, from pos_ on
    Source source_;
    uint64_t maxBytes_ = 0, readBytes_ = 0;
    std::shared_ptr<const std::string> file_;
    size_t pos_ = 0;
    int line_ = 1, col_ = 1;
    bool havePeek_ = false;
    Token peeked_;
};

// The default cap on a RIB file's size, as read (after gunzipping): Option "limits"
// "int ribmegabytes" sets it for the archives read after it.
constexpr uint64_t kDefaultMaxRibBytes = uint64_t(2048) << 20;

// Opens a file (or "-" for stdin) for a Tokenizer, gunzipping it if it is
// gzip-compressed. Throws InkrayError(kExitIO) if it cannot be opened or read.
Tokenizer::Source openMaybeGzipped(const std::string& path);

// Reads a whole file (or "-" for stdin), gunzipping if it is gzip-compressed.
// Throws InkrayError(kExitIO) if unreadable.
std::string readMaybeGzipped(const std::string& path);

}  // namespace inkray::rib
