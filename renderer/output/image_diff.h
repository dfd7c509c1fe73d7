// `render diff`: image comparison with OpenImageIO idiff's thresholds and exit codes,
// so users can guard their looks in their own test suites.
#pragma once
#include <limits>
#include <ostream>
#include <string>

namespace inkray::output {

struct DiffOptions {
    float fail = 1e-6f;          // a value differing by more than this fails...
    float failPercent = 0;       // ...and the test fails if more than this % of pixels do
    float hardFail = std::numeric_limits<float>::infinity();  // any value over this fails outright
    float warn = 1e-6f;
    float warnPercent = 0;
    std::string diffImage;       // -o: write |A - B| here
};

enum DiffResult : int { kDiffPass = 0, kDiffWarn = 1, kDiffFail = 2, kDiffSize = 3, kDiffFile = 4 };

// Compares two files; prints an idiff-style report to `report`.
DiffResult diffImages(const std::string& a, const std::string& b, const DiffOptions& options, std::ostream& report);

}  // namespace inkray::output
