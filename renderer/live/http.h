// The live server's reading of an HTTP request: the request line, the Host check
// and Content-Length, from the bytes received so far. Pure (no sockets), so the
// server and its fuzzer (fuzz/http_fuzz.cpp) share it.
#pragma once
#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <string>

namespace inkray::live {

struct HttpRequest {
    enum class Method { Get, Head, Post, Other } method = Method::Other;
    std::string path;   // as sent
    std::string route;  // the path without its query
    bool headersComplete = false;
    size_t bodyStart = std::string::npos;  // just after the blank line
    uint64_t contentLength = 0;
    bool hostAllowed = false;
};

// The Host a request names must be this server (127.0.0.1, localhost or [::1]
// with its port): a page of another site that resolves its own name to 127.0.0.1
// (DNS rebinding) sends its own name and is refused.
inline bool hostIsThisServer(const std::string& lowerHeaders, int port) {
    const size_t at = lowerHeaders.find("\r\nhost:");
    if (at == std::string::npos) return false;
    const size_t b = at + 7, e = lowerHeaders.find("\r\n", b);
    std::string host = lowerHeaders.substr(b, e == std::string::npos ? std::string::npos : e - b);
    host.erase(0, host.find_first_not_of(" \t"));
    host.erase(host.find_last_not_of(" \t") + 1);
    const std::string suffix = ":" + std::to_string(port);
    for (const char* name : {"127.0.0.1", "localhost", "[::1]"})
        if (host == name + suffix) return true;
    return false;
}

inline HttpRequest parseHttpRequest(const std::string& raw, int port) {
    HttpRequest r;
    const size_t end = raw.find("\r\n\r\n");
    r.headersComplete = end != std::string::npos;
    if (r.headersComplete) r.bodyStart = end + 4;
    size_t pathAt = std::string::npos;
    if (raw.rfind("GET ", 0) == 0) r.method = HttpRequest::Method::Get, pathAt = 4;
    else if (raw.rfind("HEAD ", 0) == 0) r.method = HttpRequest::Method::Head, pathAt = 5;
    else if (raw.rfind("POST ", 0) == 0) r.method = HttpRequest::Method::Post, pathAt = 5;
    if (pathAt != std::string::npos) {
        const size_t lineEnd = std::min(raw.find("\r\n"), raw.size());
        const size_t space = raw.find(' ', pathAt);
        r.path = raw.substr(pathAt, std::min(space, lineEnd) - pathAt);
        r.route = r.path.substr(0, r.path.find('?'));
    }
    std::string lower = raw.substr(0, r.headersComplete ? end + 2 : raw.size());
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
    r.hostAllowed = hostIsThisServer(lower, port);
    if (const size_t at = lower.find("\r\ncontent-length:"); at != std::string::npos) {
        const char* digits = lower.c_str() + at + 17;
        while (*digits == ' ' || *digits == '\t') ++digits;
        r.contentLength = std::isdigit(static_cast<unsigned char>(*digits)) ? std::strtoull(digits, nullptr, 10) : 0;
    }
    return r;
}

}  // namespace inkray::live
