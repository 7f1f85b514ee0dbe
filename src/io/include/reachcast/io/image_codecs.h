// JPEG and PNG colour images (a camera's compressed stream, image_transport's "compressed")
// through OpenCV's imgcodecs, in a library of its own (reachcast_io_codecs): imgcodecs pulls in
// some 140 libraries, which the light `reachcast` executable does not load (README).
#pragma once

#include <string>

#include "reachcast/io/recording.h"

namespace reachcast {

// The format field is "jpeg", "png", or image_transport's "rgb8; jpeg compressed bgr8" and
// the like. InputError naming the file, the topic and the field for another format, or for
// data that do not decode.
ColourImage DecodeCompressedColour(const CompressedColour& c, const std::string& file, const std::string& topic);
// format "jpeg" (quality 0..100) or "png".
CompressedColour EncodeCompressedColour(const ColourImage& image, const std::string& format, int quality = 90);

}  // namespace reachcast
