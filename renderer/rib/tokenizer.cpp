#include "rib/tokenizer.h"

#include <zlib.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "util/diagnostics.h"
#include "util/files.h"

namespace inkray::rib {

std::string readMaybeGzipped(const std::string& path) {
    if (path != "-")
        if (const std::string why = whyNotARegularFile(path); why == "is not a regular file")
            ioError("cannot read '" + path + "': it " + why);
    gzFile f = path == "-" ? gzdopen(dup(0), "rb") : gzopen(path.c_str(), "rb");
    if (!f) ioError("cannot open '" + path + "': " + std::strerror(errno));
    std::string out;
    char buf[1 << 16];
    for (;;) {
        int n = gzread(f, buf, sizeof buf);
        if (n < 0) {
            int err = 0;
            std::string msg = gzerror(f, &err);
            gzclose(f);
            ioError("cannot read '" + path + "': " + msg);
        }
        if (n == 0) break;
        out.append(buf, size_t(n));
    }
    gzclose(f);
    return out;
}

Tokenizer::Tokenizer(std::string text, std::shared_ptr<const std::string> fileName)
    : text_(std::move(text)), file_(std::move(fileName)) {}

char Tokenizer::get() {
    char c = text_[pos_++];
    if (c == '\n') {
        ++line_;
        col_ = 1;
    } else {
        ++col_;
    }
    return c;
}

const Token& Tokenizer::peek() {
    if (!havePeek_) {
        peeked_ = lex();
        havePeek_ = true;
    }
    return peeked_;
}

Token Tokenizer::next() {
    if (havePeek_) {
        havePeek_ = false;
        return std::move(peeked_);
    }
    return lex();
}

static bool isDelimiter(char c) {
    return std::isspace(static_cast<unsigned char>(c)) || c == '[' || c == ']' || c == '"' || c == '#';
}

Token Tokenizer::lex() {
    // Skip white space and comments.
    for (;;) {
        while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) get();
        if (pos_ < text_.size() && text_[pos_] == '#') {
            while (pos_ < text_.size() && text_[pos_] != '\n') get();
            continue;
        }
        break;
    }
    Token t;
    t.loc = here();
    if (pos_ >= text_.size()) return t;  // End

    char c = text_[pos_];
    if (static_cast<unsigned char>(c) >= 0x80 || (c < 0x20 && !std::isspace(static_cast<unsigned char>(c)))) {
        sceneError(t.loc, "unexpected byte 0x" + [&] {
            char b[8];
            std::snprintf(b, sizeof b, "%02x", static_cast<unsigned char>(c));
            return std::string(b);
        }() + " (binary RIB is not supported)");
    }
    if (c == '[') {
        get();
        t.kind = TokenKind::ArrayOpen;
        return t;
    }
    if (c == ']') {
        get();
        t.kind = TokenKind::ArrayClose;
        return t;
    }
    if (c == '"') {
        get();
        t.kind = TokenKind::String;
        for (;;) {
            if (pos_ >= text_.size()) sceneError(t.loc, "unterminated string");
            char d = get();
            if (d == '"') break;  // strings may span lines; only the end of input leaves one open
            if (d == '\\') {
                if (pos_ >= text_.size()) sceneError(t.loc, "unterminated string");
                char e = get();
                switch (e) {
                    case 'n': t.text += '\n'; break;
                    case 't': t.text += '\t'; break;
                    case 'r': t.text += '\r'; break;
                    case 'b': t.text += '\b'; break;
                    case 'f': t.text += '\f'; break;
                    case '\n': break;  // line continuation
                    default: t.text += e; break;
                }
                continue;
            }
            t.text += d;
        }
        return t;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '+' || c == '.') {
        size_t start = pos_;
        while (pos_ < text_.size() && !isDelimiter(text_[pos_])) get();
        std::string s = text_.substr(start, pos_ - start);
        char* end = nullptr;
        errno = 0;
        double v = std::strtod(s.c_str(), &end);
        if (end != s.c_str() + s.size() || s.empty()) sceneError(t.loc, "malformed number '" + s + "'");
        t.kind = TokenKind::Number;
        t.number = v;
        t.isInteger = s.find_first_of(".eE") == std::string::npos;
        t.text = std::move(s);
        return t;
    }
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
        size_t start = pos_;
        while (pos_ < text_.size() && !isDelimiter(text_[pos_])) get();
        t.kind = TokenKind::Request;
        t.text = text_.substr(start, pos_ - start);
        return t;
    }
    sceneError(t.loc, std::string("unexpected character '") + c + "'");
}

}  // namespace inkray::rib
