// PNG files through libpng: the figures and colourised depth frames the commands write, and
// the 16-bit depth frames an import reads. (OpenCV's imgcodecs did this before; loading it
// pulls in some 140 libraries, a fifth of a second at every start.)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace reachcast {

// An image as rows of interleaved samples: channels 1 (grey), 3 (BGR, OpenCV's order) or 4
// (BGRA); bit_depth 8 (one byte a sample) or 16 (host-order uint16_t a sample).
struct PngImage {
  int width = 0, height = 0, channels = 1, bit_depth = 8;
  std::vector<uint8_t> pixels;  // height rows of width * channels * bit_depth / 8 bytes
};

// The PNG file's bytes. InputError naming `name` for an empty image, a bad shape or a
// pixel buffer of the wrong size.
std::string EncodePng(const PngImage& image, const std::string& name);

// Decodes a PNG file as stored (grey, grey+alpha expanded to channels 2, RGB as BGR, RGBA as
// BGRA; palette images expanded to BGR; bit depths below 8 expanded to 8). InputError naming
// `name` for anything that is not a whole, valid PNG or that claims more than
// 8192 x 8192 pixels.
PngImage DecodePng(const std::string& bytes, const std::string& name);

}  // namespace reachcast
