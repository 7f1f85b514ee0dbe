// JPEG and PNG colour frames through OpenCV's imgcodecs (image_codecs.h), kept in a library of
// its own so that the light executable does not load imgcodecs.
#include "reachcast/io/image_codecs.h"

#include <cctype>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "reachcast/core/error.h"

namespace reachcast {

namespace {
// "jpeg", "png", or image_transport's "<encoding>; jpeg compressed <encoding>": the codec.
std::string CompressedCodec(const std::string& format) {
  std::string f = format;
  for (char& ch : f) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (f.find("jpeg") != std::string::npos || f.find("jpg") != std::string::npos) return "jpeg";
  if (f.find("png") != std::string::npos) return "png";
  return "";
}
}  // namespace

ColourImage DecodeCompressedColour(const CompressedColour& msg, const std::string& file, const std::string& topic) {
  const std::string codec = CompressedCodec(msg.format);
  if (codec.empty()) {
    throw InputError(file, topic + " format", msg.format, "a compressed colour image must be JPEG or PNG");
  }
  cv::Mat bgr;
  if (!msg.data.empty()) {
    bgr = cv::imdecode(cv::Mat(1, static_cast<int>(msg.data.size()), CV_8UC1, const_cast<uint8_t*>(msg.data.data())),
                       cv::IMREAD_COLOR);
  }
  if (bgr.empty()) {
    throw InputError(file, topic + " data", std::to_string(msg.data.size()) + " bytes",
                     "not a decodable " + codec + " image (truncated or another format than its format field says)");
  }
  ColourImage c;
  c.stamp = msg.stamp;
  c.width = bgr.cols;
  c.height = bgr.rows;
  c.rgb.resize(static_cast<size_t>(c.width) * c.height * 3);
  cv::Mat rgb(c.height, c.width, CV_8UC3, c.rgb.data());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return c;
}

CompressedColour EncodeCompressedColour(const ColourImage& image, const std::string& format, int quality) {
  RC_CHECK(image.rgb.size() == static_cast<size_t>(image.width) * image.height * 3,
           "colour image data does not match its size");
  RC_CHECK(format == "jpeg" || format == "png", "compressed format " + format);
  const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  CompressedColour msg;
  msg.stamp = image.stamp;
  msg.frame_id = "rgb_camera_link";
  msg.format = format;
  std::vector<int> params;
  if (format == "jpeg") params = {cv::IMWRITE_JPEG_QUALITY, quality};
  RC_CHECK(cv::imencode(format == "jpeg" ? ".jpg" : ".png", bgr, msg.data, params), "image encoding failed");
  return msg;
}

}  // namespace reachcast
