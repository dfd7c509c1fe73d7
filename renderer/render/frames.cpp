#include "render/frames.h"

#include <algorithm>
#include <cctype>
#include <climits>
#include <cstdio>

#include "util/diagnostics.h"

namespace inkray::render {

namespace {

[[noreturn]] void badSpec(const std::string& spec, const std::string& why) {
    throw InkrayError(kExitUsage, "--frames '" + spec + "': " + why);
}

// A (possibly negative) integer at s[i]; advances i.
int number(const std::string& spec, const std::string& s, size_t& i) {
    size_t j = i;
    if (j < s.size() && (s[j] == '-' || s[j] == '+')) ++j;
    const size_t digits = j;
    while (j < s.size() && std::isdigit(static_cast<unsigned char>(s[j]))) ++j;
    if (j == digits) badSpec(spec, "expected a frame number in '" + s + "'");
    long long v = 0;
    try {
        v = std::stoll(s.substr(i, j - i));
    } catch (...) {
        badSpec(spec, "frame number out of range in '" + s + "'");
    }
    if (v < INT_MIN / 2 || v > INT_MAX / 2)
        badSpec(spec, "frame number out of range in '" + s + "'");
    i = j;
    return int(v);
}

}  // namespace

FrameSet FrameSet::parse(const std::string& spec) {
    FrameSet set;
    size_t start = 0;
    while (start <= spec.size()) {
        size_t comma = spec.find(',', start);
        if (comma == std::string::npos) comma = spec.size();
        const std::string item = spec.substr(start, comma - start);
        if (item.empty()) badSpec(spec, "empty item");
        size_t i = 0;
        Range r{0, 0, 1};
        r.first = r.last = number(spec, item, i);
        if (i < item.size() && item[i] == '-') {
            ++i;
            r.last = number(spec, item, i);
            if (r.last < r.first) badSpec(spec, "range '" + item + "' ends before it starts");
            if (i < item.size() && item[i] == 'x') {
                ++i;
                r.step = number(spec, item, i);
                if (r.step < 1) badSpec(spec, "step in '" + item + "' must be at least 1");
            }
        }
        if (i != item.size())
            badSpec(spec, "unexpected '" + item.substr(i) + "' in '" + item + "'");
        set.ranges_.push_back(r);
        start = comma + 1;
    }
    return set;
}

bool FrameSet::contains(int f) const {
    for (const Range& r : ranges_)
        if (f >= r.first && f <= r.last && (f - r.first) % r.step == 0) return true;
    return false;
}

std::vector<int> FrameSet::list(size_t limit) const {
    std::vector<int> out;
    for (const Range& r : ranges_)
        for (long long f = r.first; f <= r.last; f += r.step) {
            out.push_back(int(f));
            if (out.size() > limit)
                throw InkrayError(kExitUsage,
                                  "--frames: more than " + std::to_string(limit) + " frames");
        }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
}

std::string frameFileName(const std::string& pattern, int frame) {
    std::string out;
    for (size_t i = 0; i < pattern.size();) {
        const char c = pattern[i];
        if (c == '#' || c == '@') {
            size_t n = 0;
            while (i + n < pattern.size() && pattern[i + n] == c) ++n;
            char buf[48];
            std::snprintf(buf, sizeof buf, "%0*d", int(std::min<size_t>(n, 16)), frame);
            out += buf;
            i += n;
            continue;
        }
        if (c == '%') {
            size_t j = i + 1;
            int width = 0;
            bool zero = false;
            if (j < pattern.size() && pattern[j] == '0') zero = true, ++j;
            while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j])) &&
                   width < 16)
                width = width * 10 + (pattern[j++] - '0');
            if (j < pattern.size() && pattern[j] == 'd') {
                char buf[48];
                std::snprintf(buf, sizeof buf, zero ? "%0*d" : "%*d", width, frame);
                out += buf;
                i = j + 1;
                continue;
            }
        }
        out += c;
        ++i;
    }
    return out;
}

bool hasFramePattern(const std::string& name) {
    return frameFileName(name, 1) != frameFileName(name, 2);
}

}  // namespace inkray::render
