// libFuzzer target: the live server's reading of HTTP requests (live/http.h): the
// request line, the Host check and Content-Length from whatever bytes arrive.
#include <cstddef>
#include <cstdint>
#include <string>

#include "live/http.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string raw(reinterpret_cast<const char*>(data), size);
    const inkray::live::HttpRequest r = inkray::live::parseHttpRequest(raw, 8765);
    // What the server then does with it: the body it would take stays inside the input.
    if (r.headersComplete && r.bodyStart > raw.size()) __builtin_trap();
    if (r.route.size() > r.path.size()) __builtin_trap();
    return 0;
}
