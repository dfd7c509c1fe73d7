#include "rib/tokenizer.h"

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "util/diagnostics.h"
#include "util/files.h"

namespace inkray::rib {

Tokenizer::Source openMaybeGzipped(const std::string& path) {
    if (path != "-")
        if (const std::string why = whyNotARegularFile(path); why == "is not a regular file")
            ioError("cannot read '" + path + "': it " + why);
    gzFile f = path == "-" ? gzdopen(dup(0), "rb") : gzopen(path.c_str(), "rb");
    if (!f) ioError("cannot open '" + path + "': " + std::strerror(errno));
    gzbuffer(f, 1 << 17);
    std::shared_ptr<gzFile_s> file(f, [](gzFile g) { gzclose(g); });
    return [file, path](char* dst, size_t capacity) -> size_t {
        const int n = gzread(file.get(), dst, unsigned(std::min<size_t>(capacity, 1u << 30)));
        if (n < 0) {
            int err = 0;
            const std::string msg = gzerror(file.get(), &err);
            ioError("cannot read '" + path + "': " + msg);
        }
        return size_t(n);
    };
}

std::string readMaybeGzipped(const std::string& path) {
    Tokenizer::Source src = openMaybeGzipped(path);
    std::string out;
    char buf[1 << 16];
    while (const size_t n = src(buf, sizeof buf)) out.append(buf, n);
    return out;
}

Tokenizer::Tokenizer(std::string text, std::shared_ptr<const std::string> fileName)
    : text_(std::move(text)), file_(std::move(fileName)) {}

Tokenizer::Tokenizer(Source source, std::shared_ptr<const std::string> fileName, uint64_t maxBytes)
    : source_(std::move(source)), maxBytes_(maxBytes), file_(std::move(fileName)) {}

bool Tokenizer::refill() {
    if (!source_) return false;
    // Everything before pos_ has been read: keep only the rest (tokens are built
    // as they are read, so none points into the window).
    text_.erase(0, pos_);
    pos_ = 0;
    constexpr size_t kWindow = 1 << 17;
    const size_t had = text_.size();
    text_.resize(had + kWindow);
    const size_t n = source_(text_.data() + had, kWindow);
    text_.resize(had + n);
    readBytes_ += n;
    if (n == 0) {
        source_ = nullptr;  // the end: no more reads
        return pos_ < text_.size();
    }
    if (maxBytes_ && readBytes_ > maxBytes_)
        sceneError(here(), "the file is larger than the limit of " + std::to_string(maxBytes_ >> 20) +
                               " MiB as read (after gunzipping; Option \"limits\" \"int ribmegabytes\" raises it)");
    return true;
}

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

constexpr size_t kMaxWord = 1024;  // a number or a request name

static bool isDelimiter(char c) {
    return std::isspace(static_cast<unsigned char>(c)) || c == '[' || c == ']' || c == '"' || c == '#';
}

Token Tokenizer::lex() {
    // Skip white space and comments.
    for (;;) {
        while (more() && std::isspace(static_cast<unsigned char>(cur()))) get();
        if (more() && cur() == '#') {
            while (more() && cur() != '\n') get();
            continue;
        }
        break;
    }
    Token t;
    t.loc = here();
    if (!more()) return t;  // End

    char c = cur();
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
            if (!more()) sceneError(t.loc, "unterminated string");
            char d = get();
            if (d == '"') break;  // strings may span lines; only the end of input leaves one open
            if (d == '\\') {
                if (!more()) sceneError(t.loc, "unterminated string");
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
        std::string s;
        while (more() && !isDelimiter(cur()) && s.size() <= kMaxWord) s += get();
        if (s.size() > kMaxWord) sceneError(t.loc, "number longer than " + std::to_string(kMaxWord) + " characters");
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
        t.kind = TokenKind::Request;
        while (more() && !isDelimiter(cur()) && t.text.size() <= kMaxWord) t.text += get();
        if (t.text.size() > kMaxWord) sceneError(t.loc, "request name longer than " + std::to_string(kMaxWord) + " characters");
        return t;
    }
    sceneError(t.loc, std::string("unexpected character '") + c + "'");
}

}  // namespace inkray::rib
