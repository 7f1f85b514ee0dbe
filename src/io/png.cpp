// PNG files through libpng (png.h): figures, colourised depth frames and the 16-bit depth frames
// an import reads.
#include "reachcast/io/png.h"

#include <png.h>

#include <cstring>
#include <memory>

#include "reachcast/core/error.h"

namespace reachcast {
namespace {

constexpr png_uint_32 kMaxSide = 8192;  // a 4-channel 16-bit image at most 512 MB

// libpng reports errors through a callback that must not return. Throwing through libpng's C
// frames is not safe, so the callback longjmps back to the caller, which turns the message
// into an InputError. Everything the caller changes after its setjmp lives on the heap
// (behind a pointer set before setjmp), so nothing is indeterminate after the jump.
struct ErrorState {
  jmp_buf jump;
  char message[256] = {0};
};

void OnError(png_structp png, png_const_charp msg) {
  auto* e = static_cast<ErrorState*>(png_get_error_ptr(png));
  std::strncpy(e->message, msg ? msg : "libpng error", sizeof(e->message) - 1);
  longjmp(e->jump, 1);
}
void OnWarning(png_structp, png_const_charp) {}

size_t RowBytes(const PngImage& im) {
  return static_cast<size_t>(im.width) * static_cast<size_t>(im.channels) * static_cast<size_t>(im.bit_depth / 8);
}

}  // namespace

std::string EncodePng(const PngImage& im, const std::string& name) {
  if (im.width <= 0 || im.height <= 0 || static_cast<png_uint_32>(im.width) > kMaxSide ||
      static_cast<png_uint_32>(im.height) > kMaxSide) {
    throw InputError(name, "size", std::to_string(im.width) + "x" + std::to_string(im.height),
                     "an image to write as PNG must be 1..8192 pixels on each side");
  }
  if (im.channels != 1 && im.channels != 3 && im.channels != 4) {
    throw InputError(name, "channels", std::to_string(im.channels), "must be 1, 3 or 4");
  }
  if (im.bit_depth != 8 && im.bit_depth != 16) {
    throw InputError(name, "bit depth", std::to_string(im.bit_depth), "must be 8 or 16");
  }
  if (im.pixels.size() != RowBytes(im) * static_cast<size_t>(im.height)) {
    throw InputError(name, "pixels", std::to_string(im.pixels.size()) + " bytes",
                     "expected " + std::to_string(RowBytes(im) * im.height));
  }
  ErrorState err;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, OnError, OnWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    throw std::bad_alloc();
  }
  struct Work {
    std::string out;
    std::vector<png_bytep> rows;
  };
  const auto work = std::make_unique<Work>();
  work->rows.resize(static_cast<size_t>(im.height));
  if (setjmp(err.jump)) {
    png_destroy_write_struct(&png, &info);
    throw InputError(name, "PNG", "encode", err.message);
  }
  png_set_write_fn(
      png, &work->out,
      [](png_structp p, png_bytep data, png_size_t n) {
        static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<const char*>(data), n);
      },
      [](png_structp) {});
  const int colour = im.channels == 1   ? PNG_COLOR_TYPE_GRAY
                     : im.channels == 3 ? PNG_COLOR_TYPE_RGB
                                        : PNG_COLOR_TYPE_RGBA;
  png_set_IHDR(png, info, static_cast<png_uint_32>(im.width), static_cast<png_uint_32>(im.height), im.bit_depth, colour,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 3);  // OpenCV's default: fast, a little larger than level 9
  png_write_info(png, info);
  if (im.channels >= 3) png_set_bgr(png);
  if (im.bit_depth == 16) png_set_swap(png);  // host (little-endian) samples to PNG's big-endian
  auto* base = const_cast<uint8_t*>(im.pixels.data());
  for (int y = 0; y < im.height; ++y) work->rows[static_cast<size_t>(y)] = base + RowBytes(im) * static_cast<size_t>(y);
  png_write_image(png, work->rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return std::move(work->out);
}

PngImage DecodePng(const std::string& bytes, const std::string& name) {
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0) {
    throw InputError(name, "signature", std::to_string(bytes.size()) + " bytes", "not a PNG file");
  }
  ErrorState err;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, OnError, OnWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    throw std::bad_alloc();
  }
  struct Work {
    const std::string* bytes;
    size_t at = 0;
    PngImage im;
    std::vector<png_bytep> rows;
  };
  const auto work = std::make_unique<Work>();
  work->bytes = &bytes;
  PngImage& im = work->im;
  if (setjmp(err.jump)) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(name, "PNG", "decode", err.message);
  }
  png_set_read_fn(png, work.get(), [](png_structp p, png_bytep data, png_size_t n) {
    auto* r = static_cast<Work*>(png_get_io_ptr(p));
    if (n > r->bytes->size() - r->at) png_error(p, "truncated file");
    std::memcpy(data, r->bytes->data() + r->at, n);
    r->at += n;
  });
  png_set_user_limits(png, kMaxSide, kMaxSide);
  png_set_chunk_malloc_max(png, 64u << 20);
  png_read_info(png, info);
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  const int depth = png_get_bit_depth(png, info), colour = png_get_color_type(png, info);
  if (colour == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (depth < 8) {
    if (colour == PNG_COLOR_TYPE_GRAY) png_set_expand_gray_1_2_4_to_8(png);
    png_set_packing(png);
  }
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (depth == 16) png_set_swap(png);
  png_set_bgr(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  im.width = static_cast<int>(w);
  im.height = static_cast<int>(h);
  im.channels = png_get_channels(png, info);
  im.bit_depth = png_get_bit_depth(png, info);
  const size_t row_bytes = png_get_rowbytes(png, info);
  if (row_bytes != RowBytes(im)) png_error(png, "unexpected row size");
  im.pixels.resize(row_bytes * h);
  work->rows.resize(h);
  for (png_uint_32 y = 0; y < h; ++y) work->rows[y] = im.pixels.data() + row_bytes * y;
  png_read_image(png, work->rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return std::move(im);
}

}  // namespace reachcast
