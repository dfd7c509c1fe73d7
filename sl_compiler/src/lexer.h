// Shading-language tokens. The lexer turns one file into tokens with locations;
// the preprocessor (preprocessor.h) runs directives and macros over them, and the
// parser reads what comes out.
#pragma once
#include <string>
#include <vector>

#include "diagnostics.h"

namespace inkray::sl {

enum class Tok { Identifier, Number, String, Punct, End };

struct Token {
    Tok kind = Tok::End;
    std::string text;     // identifier, punctuator, number spelling, or string contents
    double number = 0;
    Loc loc;
    bool lineStart = false;    // first token on its (logical) line: directives start here
    bool spaceBefore = false;  // white space before it (for stringizing)

    bool is(const char* p) const { return kind == Tok::Punct && text == p; }
    bool isIdent(const char* s) const { return kind == Tok::Identifier && text == s; }
};

// Lexes `text` (comments removed, backslash-newlines joined). Errors (stray
// characters, unterminated strings and comments) go to `diags`; lexing goes on.
std::vector<Token> lex(const std::string& text, const std::shared_ptr<const std::string>& file, Diagnostics& diags);

// Spells tokens back as text, one space where the source had white space.
std::string spell(const std::vector<Token>& tokens);

}  // namespace inkray::sl
