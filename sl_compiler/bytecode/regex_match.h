// match(pattern, subject) of the shading language: POSIX extended regular
// expressions (RSL documents regex(3)), found anywhere in the subject. Shared by the
// compiler (a constant pattern is checked where it is written) and the VM (which
// keeps the compiled patterns of a thread). Patterns and subjects are capped so that
// a hostile shader cannot make the matcher's backtracking run away.
#pragma once
#include <map>
#include <memory>
#include <regex>
#include <string>

namespace inkray::slo {

inline constexpr size_t kMaxRegexPattern = 1024;
inline constexpr size_t kMaxRegexSubject = 16384;

// Compiles `pattern`; on failure, false and `why` a message for the user.
inline std::unique_ptr<std::regex> compileRegex(const std::string& pattern, std::string& why) {
    if (pattern.size() > kMaxRegexPattern) {
        why = "the regular expression is longer than " + std::to_string(kMaxRegexPattern) + " characters";
        return nullptr;
    }
    try {
        return std::make_unique<std::regex>(pattern, std::regex::extended | std::regex::nosubs);
    } catch (const std::regex_error& e) {
        why = "bad regular expression \"" + pattern + "\": " + e.what();
        return nullptr;
    }
}

inline bool checkRegex(const std::string& pattern, std::string& why) { return compileRegex(pattern, why) != nullptr; }

// 1 if `pattern` is found in `subject`; false and `why` if it cannot be run.
inline bool regexMatch(const std::string& pattern, const std::string& subject, bool& found, std::string& why) {
    thread_local std::map<std::string, std::unique_ptr<std::regex>> cache;
    auto it = cache.find(pattern);
    if (it == cache.end()) {
        std::unique_ptr<std::regex> re = compileRegex(pattern, why);
        if (!re) return false;
        if (cache.size() >= 256) cache.clear();
        it = cache.emplace(pattern, std::move(re)).first;
    }
    if (subject.size() > kMaxRegexSubject) {
        why = "the string is longer than " + std::to_string(kMaxRegexSubject) + " characters";
        return false;
    }
    try {
        found = std::regex_search(subject, *it->second);
    } catch (const std::regex_error& e) {
        why = std::string("the regular expression could not be run: ") + e.what();
        return false;
    }
    return true;
}

}  // namespace inkray::slo
