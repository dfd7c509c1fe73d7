#include "output/image_diff.h"

#include "output/image_io.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <cmath>
#include <filesystem>
#include <iomanip>

namespace inkray::output {

OIIO_NAMESPACE_USING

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
    ImageSpec sa(ia.width, ia.height, ia.channels(), TypeDesc::FLOAT);
    sa.x = ia.x, sa.y = ia.y;
    sa.channelnames = ia.channelNames;
    ImageBuf A(sa, ia.pixels.data()), B(sa, ib.pixels.data());
    const ImageBuf &Ac = A, &Bc = B;
    ImageBufAlgo::CompareResults r = ImageBufAlgo::compare(Ac, Bc, o.fail, o.warn);
    // r.error is not checked: OIIO sets it whenever any value exceeds the failure
    // threshold; both images were read and their sizes match.
    const double npels = double(sa.image_pixels());
    report << std::setprecision(6);
    report << "  Mean error = " << r.meanerror << "\n";
    report << "  RMS error = " << r.rms_error << "\n";
    report << "  Peak SNR = " << r.PSNR << "\n";
    report << "  Max error  = " << r.maxerror;
    if (r.maxerror > 0)
        report << " @ (" << r.maxx << ", " << r.maxy << ", " << (r.maxc < sa.nchannels ? sa.channel_name(r.maxc) : "?")
               << ")";
    report << "\n";
    report << "  " << r.nwarn << " pixels (" << 100.0 * double(r.nwarn) / npels << "%) over " << o.warn << "\n";
    report << "  " << r.nfail << " pixels (" << 100.0 * double(r.nfail) / npels << "%) over " << o.fail << "\n";
    if (!o.diffImage.empty()) {
        ImageBuf diff = ImageBufAlgo::absdiff(A, B);
        if (!diff.write(o.diffImage)) report << "warning: cannot write '" << o.diffImage << "'\n";
    }
    DiffResult result = kDiffPass;
    if (double(r.nfail) > o.failPercent / 100.0 * npels || r.maxerror > o.hardFail || std::isnan(r.maxerror)) result = kDiffFail;
    else if (double(r.nwarn) > o.warnPercent / 100.0 * npels) result = kDiffWarn;
    report << (result == kDiffPass ? "PASS" : result == kDiffWarn ? "WARNING" : "FAILURE") << "\n";
    return result;
}

}  // namespace inkray::output
