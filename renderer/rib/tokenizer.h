// ASCII RIB tokenizer. Input may be gzip-compressed (read transparently by zlib).
#pragma once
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

class Tokenizer {
public:
    Tokenizer(std::string text, std::shared_ptr<const std::string> fileName);
    Token next();
    const Token& peek();

private:
    Token lex();
    SourceLoc here() const { return SourceLoc{file_, line_, col_}; }
    char get();
    std::string text_;
    std::shared_ptr<const std::string> file_;
    size_t pos_ = 0;
    int line_ = 1, col_ = 1;
    bool havePeek_ = false;
    Token peeked_;
};

// Reads a whole file (or "-" for stdin), gunzipping if it is gzip-compressed.
// Throws InkrayError(kExitIO) if unreadable.
std::string readMaybeGzipped(const std::string& path);

}  // namespace inkray::rib
