// Frame selection and frame-numbered file names for animation batches
// (docs/animation.md): `--frames 1-10,20,30-40x2`, and `####`, `@@@@` or `%04d`
// in output names.
#pragma once
#include <string>
#include <vector>

namespace inkray::render {

class FrameSet {
  public:
    // "1-10,20,30-40x2": single frames, ranges (first-last, either order of
    // writing is an error), and ranges with a step. Throws InkrayError(kExitUsage).
    static FrameSet parse(const std::string& spec);
    bool contains(int frame) const;
    // Every frame, in increasing order, once each; throws InkrayError(kExitUsage)
    // past `limit` frames.
    std::vector<int> list(size_t limit = 1000000) const;
    bool empty() const { return ranges_.empty(); }

  private:
    struct Range {
        int first, last, step;
    };
    std::vector<Range> ranges_;
};

// `pattern` with the frame number put in: a run of N '#' or N '@' becomes the
// number padded to N digits; "%d" and "%0Nd" work as in printf. Without any of
// these the name is returned unchanged.
std::string frameFileName(const std::string& pattern, int frame);
bool hasFramePattern(const std::string& name);

}  // namespace inkray::render
