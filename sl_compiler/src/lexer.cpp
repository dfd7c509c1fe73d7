#include "lexer.h"

#include <cctype>
#include <cstdlib>
#include <cstring>

namespace inkray::sl {

std::vector<Token> lex(const std::string& text, const std::shared_ptr<const std::string>& file, Diagnostics& diags) {
    std::vector<Token> out;
    size_t i = 0;
    int line = 1, col = 1;
    bool lineStart = true, space = false;
    auto peek = [&](size_t k = 0) { return i + k < text.size() ? text[i + k] : '\0'; };
    auto advance = [&]() {
        if (text[i] == '\n') {
            ++line;
            col = 1;
        } else {
            ++col;
        }
        ++i;
    };
    static const char* puncts3[] = {"<<=", ">>="};
    static const char* puncts2[] = {"+=", "-=", "*=", "/=", "==", "!=", "<=", ">=", "&&", "||", "++", "--", "##", "<<", ">>"};
    while (i < text.size()) {
        char c = text[i];
        if (c == '\\' && peek(1) == '\n') {  // line continuation
            advance();
            advance();
            space = true;
            continue;
        }
        if (c == '\\' && peek(1) == '\r' && peek(2) == '\n') {
            advance(), advance(), advance();
            space = true;
            continue;
        }
        if (c == '\n') {
            advance();
            lineStart = true;
            space = false;
            continue;
        }
        if (std::isspace(static_cast<unsigned char>(c))) {
            advance();
            space = true;
            continue;
        }
        if (c == '/' && peek(1) == '/') {
            while (i < text.size() && text[i] != '\n') advance();
            continue;
        }
        if (c == '/' && peek(1) == '*') {
            Loc start{file, line, col};
            advance(), advance();
            bool closed = false;
            while (i < text.size()) {
                if (text[i] == '*' && peek(1) == '/') {
                    advance(), advance();
                    closed = true;
                    break;
                }
                advance();
            }
            if (!closed) diags.error(start, "unterminated comment");
            space = true;
            continue;
        }
        Token t;
        t.loc = Loc{file, line, col};
        t.lineStart = lineStart;
        t.spaceBefore = space;
        lineStart = false;
        space = false;
        if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
            size_t s = i;
            while (i < text.size() && (std::isalnum(static_cast<unsigned char>(text[i])) || text[i] == '_')) advance();
            t.kind = Tok::Identifier;
            t.text = text.substr(s, i - s);
        } else if (std::isdigit(static_cast<unsigned char>(c)) || (c == '.' && std::isdigit(static_cast<unsigned char>(peek(1))))) {
            size_t s = i;
            while (i < text.size() && (std::isdigit(static_cast<unsigned char>(text[i])) || text[i] == '.')) advance();
            if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
                size_t save = i;
                int saveCol = col;
                advance();
                if (peek() == '+' || peek() == '-') advance();
                if (std::isdigit(static_cast<unsigned char>(peek()))) {
                    while (std::isdigit(static_cast<unsigned char>(peek()))) advance();
                } else {
                    i = save, col = saveCol;  // "1e" then an identifier
                }
            }
            t.kind = Tok::Number;
            t.text = text.substr(s, i - s);
            if (peek() == 'f' || peek() == 'F') advance();  // C-style suffix, accepted
            char* end = nullptr;
            t.number = std::strtod(t.text.c_str(), &end);
            if (end != t.text.c_str() + t.text.size()) diags.error(t.loc, "malformed number '" + t.text + "'");
        } else if (c == '"') {
            advance();
            t.kind = Tok::String;
            bool closed = false;
            while (i < text.size() && text[i] != '\n') {
                char d = text[i];
                advance();
                if (d == '"') {
                    closed = true;
                    break;
                }
                if (d == '\\' && i < text.size()) {
                    char e = text[i];
                    advance();
                    t.text += e == 'n' ? '\n' : e == 't' ? '\t' : e;
                    continue;
                }
                t.text += d;
            }
            if (!closed) diags.error(t.loc, "unterminated string");
        } else {
            t.kind = Tok::Punct;
            std::string p;
            for (const char* q : puncts3)
                if (text.compare(i, 3, q) == 0) p = q;
            if (p.empty())
                for (const char* q : puncts2)
                    if (text.compare(i, 2, q) == 0) p = q;
            if (p.empty() && std::strchr("()[]{},;.?:+-*/%^!=<>&|~#", c)) p = std::string(1, c);
            if (p.empty()) {
                char buf[8];
                std::snprintf(buf, sizeof buf, "%02x", static_cast<unsigned char>(c));
                diags.error(t.loc, std::isprint(static_cast<unsigned char>(c))
                                       ? std::string("unexpected character '") + c + "'"
                                       : std::string("unexpected byte 0x") + buf);
                advance();
                continue;
            }
            for (size_t k = 0; k < p.size(); ++k) advance();
            t.text = p;
        }
        out.push_back(std::move(t));
    }
    return out;
}

std::string spell(const std::vector<Token>& tokens) {
    std::string s;
    for (size_t i = 0; i < tokens.size(); ++i) {
        if (i && (tokens[i].spaceBefore || tokens[i].lineStart)) s += ' ';
        if (tokens[i].kind == Tok::String) {
            s += '"';
            for (char c : tokens[i].text) {
                if (c == '"' || c == '\\') s += '\\';
                if (c == '\n') {
                    s += "\\n";
                    continue;
                }
                s += c;
            }
            s += '"';
        } else {
            s += tokens[i].text;
        }
    }
    return s;
}

}  // namespace inkray::sl
