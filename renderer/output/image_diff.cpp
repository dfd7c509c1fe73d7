#include "output/image_diff.h"

#include "output/image_io.h"
#include "output/oiio_backend.h"

#include <cmath>
#include <filesystem>
#include <iomanip>

namespace inkray::output {

DiffResult diffImages(const std::string& a, const std::string& b, const DiffOptions& o, std::ostream& report) {
    // Read directly (not through the shared ImageCache, which would keep stale copies
    // of files rewritten in the same process).
    Image ia, ib;
    for (auto [path, img] : {std::pair{&a, &ia}, std::pair{&b, &ib}}) {
        try {
            *img = readImage(*path);
        } catch (const std::exception& e) {
            report << "error: " << e.what() << "\n";
            return kDiffFile;
        }
    }
    report << "Comparing \"" << a << "\" and \"" << b << "\"\n";
    if (ia.width != ib.width || ia.height != ib.height || ia.channels() != ib.channels() || ia.x != ib.x ||
        ia.y != ib.y) {
        report << "Images do not match in size: (" << ia.width << "x" << ia.height << "x" << ia.channels()
               << ") versus (" << ib.width << "x" << ib.height << "x" << ib.channels() << ")\n";
        return kDiffSize;
    }
    // Infinite values that agree (background depth) are equal, not NaN apart.
    for (size_t i = 0; i < ia.pixels.size(); ++i)
        if (std::isinf(ia.pixels[i]) && ia.pixels[i] == ib.pixels[i]) ia.pixels[i] = ib.pixels[i] = 0;
    CompareStats r;
    std::string why;
    OiioBackend* oiio = oiioBackendOrNull(&why);
    if (!oiio) {
        report << "error: " << why << "\n";
        return kDiffFile;
    }
    r = oiio->compare(ia, ib, o.fail, o.warn);
    const double npels = double(ia.width) * double(ia.height);
    report << std::setprecision(6);
    report << "  Mean error = " << r.meanError << "\n";
    report << "  RMS error = " << r.rmsError << "\n";
    report << "  Peak SNR = " << r.psnr << "\n";
    report << "  Max error  = " << r.maxError;
    if (r.maxError > 0)
        report << " @ (" << r.maxX << ", " << r.maxY << ", "
               << (r.maxChannel < ia.channels() ? ia.channelNames[size_t(r.maxChannel)] : "?") << ")";
    report << "\n";
    report << "  " << r.warned << " pixels (" << 100.0 * double(r.warned) / npels << "%) over " << o.warn << "\n";
    report << "  " << r.failed << " pixels (" << 100.0 * double(r.failed) / npels << "%) over " << o.fail << "\n";
    if (!o.diffImage.empty()) {
        const std::string err = oiio->writeDifference(ia, ib, o.diffImage);
        if (!err.empty()) report << "warning: cannot write '" << o.diffImage << "'\n";
    }
    DiffResult result = kDiffPass;
    if (double(r.failed) > o.failPercent / 100.0 * npels || r.maxError > o.hardFail || std::isnan(r.maxError)) result = kDiffFail;
    else if (double(r.warned) > o.warnPercent / 100.0 * npels) result = kDiffWarn;
    report << (result == kDiffPass ? "PASS" : result == kDiffWarn ? "WARNING" : "FAILURE") << "\n";
    return result;
}

}  // namespace inkray::output
