#include "output/image_diff.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <cmath>
#include <filesystem>
#include <iomanip>

namespace inkray::output {

OIIO_NAMESPACE_USING

DiffResult diffImages(const std::string& a, const std::string& b, const DiffOptions& o, std::ostream& report) {
    ImageBuf A(a), B(b);
    for (ImageBuf* img : {&A, &B}) {
        if (!img->read(0, 0, true, TypeDesc::FLOAT)) {
            report << "error: cannot read '" << img->name() << "': " << img->geterror() << "\n";
            return kDiffFile;
        }
    }
    const ImageSpec &sa = A.spec(), &sb = B.spec();
    report << "Comparing \"" << a << "\" and \"" << b << "\"\n";
    if (sa.width != sb.width || sa.height != sb.height || sa.nchannels != sb.nchannels || sa.x != sb.x ||
        sa.y != sb.y) {
        report << "Images do not match in size: (" << sa.width << "x" << sa.height << "x" << sa.nchannels
               << ") versus (" << sb.width << "x" << sb.height << "x" << sb.nchannels << ")\n";
        return kDiffSize;
    }
    // Infinite values that agree (background depth) are equal, not NaN apart.
    auto sanitize = [](ImageBuf& img, const ImageBuf& other) {
        const ImageSpec& s = img.spec();
        std::vector<float> pa(size_t(s.image_pixels()) * size_t(s.nchannels)), pb(pa.size());
        img.get_pixels(img.roi(), TypeDesc::FLOAT, pa.data());
        other.get_pixels(other.roi(), TypeDesc::FLOAT, pb.data());
        bool changed = false;
        for (size_t i = 0; i < pa.size(); ++i)
            if (std::isinf(pa[i]) && pa[i] == pb[i]) {
                pa[i] = 0;
                changed = true;
            }
        if (changed) img.set_pixels(img.roi(), TypeDesc::FLOAT, pa.data());
        return changed;
    };
    ImageBuf Ac = A, Bc = B;
    if (sanitize(Ac, B)) sanitize(Bc, A);
    ImageBufAlgo::CompareResults r = ImageBufAlgo::compare(Ac, Bc, o.fail, o.warn);
    if (r.error) {
        report << "error: comparison failed\n";
        return kDiffFile;
    }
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
