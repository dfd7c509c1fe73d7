// match(pattern, subject) of the shading language: POSIX extended regular
// expressions (RSL documents regex(3)), found anywhere in the subject. Shared by the
// compiler (a constant pattern is checked where it is written) and the VM (which
// keeps the compiled patterns of a thread). A hostile shader can make neither the
// memory nor the time run away: patterns are capped by length and by the size of
// the automaton they expand to (counted repetitions multiply it: "(a{99}){99}" is
// ten thousand states), the matcher is the polynomial one (no backtracking, and a
// recursion no deeper than the automaton), and a match reports its cost so that
// the VM can charge it to the shader's step budget.
#pragma once
#include <algorithm>
#include <cstdint>
#include <map>
#include <memory>
#include <regex>
#include <string>
#include <vector>

namespace inkray::slo {

inline constexpr size_t kMaxRegexPattern = 1024;
inline constexpr size_t kMaxRegexSubject = 16384;
inline constexpr uint64_t kMaxRegexStates = 4096;

// An upper bound on the states of the automaton `pattern` compiles to: every atom
// counts one, a repetition {m,n} multiplies what it repeats by max(m, n) + 1, and
// *, + and ? add one. Saturates well above the limit instead of overflowing.
inline uint64_t regexStatesEstimate(const std::string& p) {
    constexpr uint64_t kHuge = uint64_t(1) << 40;
    std::vector<uint64_t> groups{0};  // the states so far of each open group
    uint64_t last = 0;                // the last atom or closed group (what a repetition repeats)
    auto add = [&](uint64_t s) {
        groups.back() = std::min(kHuge, groups.back() + s);
        last = s;
    };
    for (size_t k = 0; k < p.size(); ++k) {
        const char c = p[k];
        if (c == '\\' && k + 1 < p.size()) {
            ++k;
            add(1);
        } else if (c == '[') {
            size_t j = k + 1;
            if (j < p.size() && p[j] == '^') ++j;
            if (j < p.size() && p[j] == ']') ++j;
            while (j < p.size() && p[j] != ']') {
                if (p[j] == '[' && j + 1 < p.size() && (p[j + 1] == ':' || p[j + 1] == '.' || p[j + 1] == '=')) {
                    const size_t close = p.find(std::string(1, p[j + 1]) + "]", j + 2);
                    j = close == std::string::npos ? p.size() : close + 2;
                } else {
                    ++j;
                }
            }
            k = std::min(j, p.size());
            add(2);  // a bracket state is heavier than a character's
        } else if (c == '(') {
            groups.push_back(0);
            last = 0;
        } else if (c == ')' && groups.size() > 1) {
            const uint64_t g = groups.back() + 2;
            groups.pop_back();
            add(g);
        } else if (c == '|') {
            groups.back() = std::min(kHuge, groups.back() + 2);
            last = 0;
        } else if (c == '*' || c == '+' || c == '?') {
            groups.back() = std::min(kHuge, groups.back() + 2);
        } else if (c == '{') {
            uint64_t m = 0, n = 0;
            size_t j = k + 1;
            while (j < p.size() && p[j] >= '0' && p[j] <= '9') m = std::min(kHuge, m * 10 + uint64_t(p[j++] - '0'));
            n = m;
            if (j < p.size() && p[j] == ',') {
                ++j;
                n = 0;
                while (j < p.size() && p[j] >= '0' && p[j] <= '9') n = std::min(kHuge, n * 10 + uint64_t(p[j++] - '0'));
            }
            k = j < p.size() ? j : p.size();  // at the '}' (or the end)
            const uint64_t times = std::max(m, n) + 1;
            const uint64_t grown = last > 0 && times > kHuge / last ? kHuge : last * times;
            groups.back() = std::min(kHuge, groups.back() - std::min(groups.back(), last) + grown);
            last = grown;
        } else {
            add(1);
        }
    }
    uint64_t total = 0;
    for (uint64_t g : groups) total = std::min(kHuge, total + g);
    return total + 2;
}

// Compiles `pattern`; on failure, null and `why` a message for the user.
inline std::unique_ptr<std::regex> compileRegex(const std::string& pattern, std::string& why) {
    if (pattern.size() > kMaxRegexPattern) {
        why = "the regular expression is longer than " + std::to_string(kMaxRegexPattern) + " characters";
        return nullptr;
    }
    if (regexStatesEstimate(pattern) > kMaxRegexStates) {
        why = "the regular expression \"" + pattern + "\" is too complex (its repetitions expand to more than " +
              std::to_string(kMaxRegexStates) + " states)";
        return nullptr;
    }
    try {
        return std::make_unique<std::regex>(pattern, std::regex::extended | std::regex::nosubs |
                                                          std::regex_constants::__polynomial);
    } catch (const std::regex_error& e) {
        why = "bad regular expression \"" + pattern + "\": " + e.what();
        return nullptr;
    }
}

inline bool checkRegex(const std::string& pattern, std::string& why) { return compileRegex(pattern, why) != nullptr; }

// 1 if `pattern` is found in `subject`; false and `why` if it cannot be run.
// `charge(cost)` is called before the search with its work (compiling, and states
// visited / 64; at least 1), so that a caller over its budget can stop first.
template <class Charge>
bool regexMatch(const std::string& pattern, const std::string& subject, bool& found, std::string& why,
                Charge&& charge) {
    struct Compiled {
        std::unique_ptr<std::regex> re;
        uint64_t states = 0;
    };
    thread_local std::map<std::string, Compiled> cache;
    uint64_t cost = 1;
    auto it = cache.find(pattern);
    if (it == cache.end()) {
        Compiled c;
        c.re = compileRegex(pattern, why);
        if (!c.re) return false;
        c.states = regexStatesEstimate(pattern);
        if (cache.size() >= 64) cache.clear();  // at most 64 × kMaxRegexStates states kept
        it = cache.emplace(pattern, std::move(c)).first;
        cost += it->second.states;  // compiling
    }
    if (subject.size() > kMaxRegexSubject) {
        why = "the string is longer than " + std::to_string(kMaxRegexSubject) + " characters";
        return false;
    }
    cost += (uint64_t(subject.size()) + 1) * it->second.states / 64;
    charge(cost);
    try {
        found = std::regex_search(subject, *it->second.re);
    } catch (const std::regex_error& e) {
        why = std::string("the regular expression could not be run: ") + e.what();
        return false;
    }
    return true;
}

}  // namespace inkray::slo
