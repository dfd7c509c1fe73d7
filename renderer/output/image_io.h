// Image files through OpenImageIO: EXR (multi-channel, half colour and float data,
// metadata) and 8-bit formats by extension (PNG, TIFF, JPEG) through the OCIO
// display transform. Every write goes to a temporary file renamed into place.
#pragma once
#include <string>

#include "output/color.h"
#include "output/image.h"

namespace inkray::output {

// Writes `image` to `path`; the format follows the extension. 8-bit formats get the
// colour channels (R G B [A]) display-transformed; EXR keeps scene-linear floats.
// Throws InkrayError(kExitIO) with the reason on failure; no partial file remains.
// Throws (kExitIO) unless `path` can be written: its folder exists and is
// writable, and it is not itself a folder or a read-only file. Checked for every
// output before a frame renders, so a bad output is reported at once, not after it.
void checkCanWrite(const std::string& path);

void writeImage(const std::string& path, const Image& image, const ColorManager& color);

// Threads that compress an EXR's blocks of lines (0: all cores); the file's bytes
// are the same for any count.
void setWriterThreads(int threads);

// Reads any OIIO-readable image as floats.
Image readImage(const std::string& path);

// True for extensions written as 8-bit display-referred images.
bool isDisplayFormat(const std::string& path);

}  // namespace inkray::output
