// `render diff`: image comparison with OpenImageIO idiff's thresholds and exit codes,
// so users can guard their looks in their own test suites.
#pragma once
#include <cmath>
#include <limits>
#include <ostream>
#include <string>

#include "output/image.h"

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

// The mean absolute difference of the R, G, B values of two images of the same
// size (the first three channels): the error figure of the sampling benchmarks and tests.
inline double meanAbsRgbDifference(const Image& a, const Image& b) {
    double e = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x)
            for (int c = 0; c < 3; ++c) e += std::abs(double(a.at(x, y)[c]) - double(b.at(x, y)[c]));
    return e / (3.0 * a.width * a.height);
}

// Compares two files; prints an idiff-style report to `report`.
DiffResult diffImages(const std::string& a, const std::string& b, const DiffOptions& options, std::ostream& report);

}  // namespace inkray::output
