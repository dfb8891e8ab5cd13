// PNG through libpng (classic API: exact 16-bit values, no gamma conversion) and JPEG through
// libjpeg(-turbo). libpng and libjpeg report errors with longjmp; the C++ objects that must be
// destroyed live outside the setjmp frames and are released after the jump.
#include "pickpose/io/image_io.h"

#include <png.h>
#include <jpeglib.h>

#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>

#include "pickpose/core/error.h"
#include "pickpose/io/file_util.h"

namespace pickpose {
namespace {

// deflate cannot expand data more than about 1032 times: larger image claims are lies.
constexpr std::uint64_t kDeflateMaxRatio = 1100;
constexpr int kMaxSide = 1 << 16;

struct FileCloser {
  void operator()(std::FILE* f) const { if (f) std::fclose(f); }
};
using FilePtr = std::unique_ptr<std::FILE, FileCloser>;

FilePtr OpenOrFail(const std::string& path, const char* mode) {
  if (mode[0] == 'r') Require(io_detail::IsFile(path), path, ": cannot open image (no such file)");
  FilePtr f(std::fopen(path.c_str(), mode));
  if (!f) Fail(path, ": cannot open image for ", mode[0] == 'r' ? "reading" : "writing");
  return f;
}

// ---------------------------------------------------------------------------------------- PNG

struct PngErrorState {
  std::jmp_buf jump;
  char message[256] = {0};
};

void PngError(png_structp png, png_const_charp msg) {
  auto* state = static_cast<PngErrorState*>(png_get_error_ptr(png));
  std::snprintf(state->message, sizeof(state->message), "%s", msg);
  std::longjmp(state->jump, 1);
}
void PngWarning(png_structp, png_const_charp) {}

// Decoded PNG: 8 or 16 bits per channel, 1-4 channels, after palette / low-bit-depth expansion.
struct PngPixels {
  int width = 0, height = 0, channels = 0, bit_depth = 0;
  std::vector<unsigned char> bytes;  // row-major; 16-bit samples in host byte order
};

// The one libpng read set-up of every PNG reader: creates the read and info structs with `state`
// as the error handler, reads the header (sides limited to kMaxSide), runs body(png, info) and
// destroys both. Returns false after a libpng error (a longjmp back here; its text in
// state->message) or when body returns false. body must hold no C++ objects with destructors: a
// longjmp skips them.
template <class Body>
bool RunPngRead(std::FILE* file, PngErrorState* state, Body body) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, state, PngError, PngWarning);
  if (!png) {
    std::snprintf(state->message, sizeof(state->message), "libpng could not start");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(state->jump)) {
    png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
    return false;
  }
  png_set_user_limits(png, kMaxSide, kMaxSide);
  png_init_io(png, file);
  png_read_info(png, info);
  const bool ok = body(png, info);
  png_destroy_read_struct(&png, &info, nullptr);
  return ok;
}

// Returns false with state->message set on a libpng error or an implausible header.
bool DecodePng(std::FILE* file, std::uint64_t file_size, bool keep16, PngPixels* out, PngErrorState* state,
               std::vector<png_bytep>* rows) {
  return RunPngRead(file, state, [&](png_structp png, png_infop info) {
    const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
    const int color_type = png_get_color_type(png, info);
    const int depth = png_get_bit_depth(png, info);
    if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (color_type == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
    if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
    if (depth == 16) {
      if (keep16) {
        if (io_detail::HostIsLittleEndian()) png_set_swap(png);
      } else {
        png_set_scale_16(png);
      }
    }
    png_read_update_info(png, info);
    const int channels = png_get_channels(png, info);
    const int out_depth = png_get_bit_depth(png, info);
    const std::uint64_t row_bytes = png_get_rowbytes(png, info);
    const std::uint64_t total = row_bytes * h;
    if (total > file_size * kDeflateMaxRatio + 4096) {
      std::snprintf(state->message, sizeof(state->message),
                    "header claims %ux%u pixels, more than %llu compressed bytes can hold (size check before allocation)",
                    static_cast<unsigned>(w), static_cast<unsigned>(h), static_cast<unsigned long long>(file_size));
      return false;
    }
    out->width = static_cast<int>(w);
    out->height = static_cast<int>(h);
    out->channels = channels;
    out->bit_depth = out_depth;
    out->bytes.resize(total);
    rows->resize(h);
    for (png_uint_32 y = 0; y < h; ++y) (*rows)[y] = out->bytes.data() + y * row_bytes;
    png_read_image(png, rows->data());
    png_read_end(png, nullptr);
    return true;
  });
}

// `name` labels the errors (a path, or what an in-memory image is, e.g. "request field 'depth'").
PngPixels PngPixelsFrom(std::FILE* f, std::uint64_t size, const std::string& name, bool keep16) {
  unsigned char sig[8] = {0};
  const std::size_t got = std::fread(sig, 1, 8, f);
  Require(got == 8 && png_sig_cmp(sig, 0, 8) == 0, name, ": not a PNG file (bad signature)");
  std::rewind(f);
  PngPixels pixels;
  auto state = std::make_unique<PngErrorState>();
  std::vector<png_bytep> rows;
  if (!DecodePng(f, size, keep16, &pixels, state.get(), &rows)) {
    Fail(name, ": cannot read PNG: ", state->message);
  }
  Require(pixels.width > 0 && pixels.height > 0, name, ": PNG has zero size");
  return pixels;
}

struct PngWriteState {
  PngErrorState error;
};

bool EncodePng(std::FILE* file, int width, int height, int channels, int bit_depth, const unsigned char* data,
               PngErrorState* state, std::vector<png_bytep>* rows) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, state, PngError, PngWarning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(state->jump)) {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    return false;
  }
  png_init_io(png, file);
  const int type = channels == 1 ? PNG_COLOR_TYPE_GRAY : channels == 2 ? PNG_COLOR_TYPE_GRAY_ALPHA
                 : channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGB_ALPHA;
  png_set_IHDR(png, info, width, height, bit_depth, type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (bit_depth == 16 && io_detail::HostIsLittleEndian()) png_set_swap(png);
  const std::size_t row_bytes = static_cast<std::size_t>(width) * channels * (bit_depth / 8);
  rows->resize(height);
  for (int y = 0; y < height; ++y) (*rows)[y] = const_cast<unsigned char*>(data) + y * row_bytes;
  png_write_image(png, rows->data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

template <typename T>
void WritePngImpl(const std::string& path, const Image<T>& image, int bit_depth) {
  Require(!image.Empty(), path, ": cannot write an empty image (", image.width, "x", image.height, ")");
  Require(image.data.size() == static_cast<std::size_t>(image.width) * image.height * image.channels, path,
          ": image data holds ", image.data.size(), " values for ", image.width, "x", image.height, "x",
          image.channels);
  FilePtr f = OpenOrFail(path, "wb");
  auto state = std::make_unique<PngErrorState>();
  std::vector<png_bytep> rows;
  const bool ok = EncodePng(f.get(), image.width, image.height, image.channels, bit_depth,
                            reinterpret_cast<const unsigned char*>(image.data.data()), state.get(), &rows);
  if (!ok) Fail(path, ": cannot write PNG: ", state->message);
  std::FILE* raw = f.release();
  Require(std::fclose(raw) == 0, path, ": write failed on close");
}

// --------------------------------------------------------------------------------------- JPEG

struct JpegError {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX] = {0};
  int warnings = 0;
};

void JpegExit(j_common_ptr cinfo) {
  auto* err = reinterpret_cast<JpegError*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, err->message);
  std::longjmp(err->jump, 1);
}
void JpegMessage(j_common_ptr cinfo, int level) {
  // level -1: a warning (e.g. premature end of data); keep the first one's text.
  auto* err = reinterpret_cast<JpegError*>(cinfo->err);
  if (level < 0) {
    if (err->warnings++ == 0) (*cinfo->err->format_message)(cinfo, err->message);
  }
}

void CreateJpeg(jpeg_decompress_struct* cinfo) { jpeg_create_decompress(cinfo); }
void CreateJpeg(jpeg_compress_struct* cinfo) { jpeg_create_compress(cinfo); }

// The one libjpeg error set-up of every reader and writer: creates `cinfo` with `err` as its error
// manager, runs body(cinfo) and destroys cinfo. A libjpeg error longjmps back here; then the
// function returns false with libjpeg's text in err->message (warnings are counted in
// err->warnings). body must hold no C++ objects with destructors: a longjmp skips them.
template <class Cinfo, class Body>
bool RunJpeg(Cinfo* cinfo, JpegError* err, Body body) {
  cinfo->err = jpeg_std_error(&err->mgr);
  err->mgr.error_exit = JpegExit;
  err->mgr.emit_message = JpegMessage;
  if (setjmp(err->jump)) {
    jpeg_destroy(reinterpret_cast<j_common_ptr>(cinfo));
    return false;
  }
  CreateJpeg(cinfo);
  body(cinfo);
  jpeg_destroy(reinterpret_cast<j_common_ptr>(cinfo));
  return true;
}

bool DecodeJpeg(std::FILE* file, bool grey_ok, ImageU8* out, JpegError* err) {
  jpeg_decompress_struct cinfo;
  return RunJpeg(&cinfo, err, [&](jpeg_decompress_struct* ci) {
    jpeg_stdio_src(ci, file);
    jpeg_read_header(ci, TRUE);
    ci->out_color_space = (grey_ok && ci->num_components == 1) ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_start_decompress(ci);
    const int w = static_cast<int>(ci->output_width), h = static_cast<int>(ci->output_height);
    const int c = ci->output_components;
    out->width = w;
    out->height = h;
    out->channels = c;
    out->data.assign(static_cast<std::size_t>(w) * h * c, 0);
    while (ci->output_scanline < ci->output_height) {
      JSAMPROW row = out->data.data() + static_cast<std::size_t>(ci->output_scanline) * w * c;
      jpeg_read_scanlines(ci, &row, 1);
    }
    jpeg_finish_decompress(ci);
  });
}

ImageU8 JpegFrom(std::FILE* f, const std::string& name, bool keep_channels) {
  auto err = std::make_unique<JpegError>();
  ImageU8 image;
  if (!DecodeJpeg(f, keep_channels, &image, err.get())) Fail(name, ": cannot read JPEG: ", err->message);
  Require(err->warnings == 0, name, ": corrupt or truncated JPEG: ", err->message);
  Require(!image.Empty(), name, ": JPEG has zero size");
  return image;
}

bool EncodeJpeg(std::FILE* file, const ImageU8& image, int quality, JpegError* err) {
  jpeg_compress_struct cinfo;
  return RunJpeg(&cinfo, err, [&](jpeg_compress_struct* ci) {
    jpeg_stdio_dest(ci, file);
    ci->image_width = static_cast<JDIMENSION>(image.width);
    ci->image_height = static_cast<JDIMENSION>(image.height);
    ci->input_components = image.channels;
    ci->in_color_space = image.channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(ci);
    jpeg_set_quality(ci, quality, TRUE);
    jpeg_start_compress(ci, TRUE);
    while (ci->next_scanline < ci->image_height) {
      JSAMPROW row = const_cast<JSAMPLE*>(image.data.data()) +
                     static_cast<std::size_t>(ci->next_scanline) * image.width * image.channels;
      jpeg_write_scanlines(ci, &row, 1);
    }
    jpeg_finish_compress(ci);
  });
}

// By content (the SOI marker and the first marker's 0xFF); leaves the stream at its start.
bool IsJpeg(std::FILE* f) {
  unsigned char sig[3] = {0};
  const bool jpeg = std::fread(sig, 1, 3, f) == 3 && sig[0] == 0xFF && sig[1] == 0xD8 && sig[2] == 0xFF;
  std::rewind(f);
  return jpeg;
}

// The 8-bit reader of files and memory alike.
ImageU8 ReadU8(std::FILE* f, std::uint64_t size, const std::string& name, bool keep_channels) {
  if (IsJpeg(f)) return JpegFrom(f, name, keep_channels);
  const PngPixels px = PngPixelsFrom(f, size, name, false);
  ImageU8 image;
  image.width = px.width;
  image.height = px.height;
  const std::size_t n = static_cast<std::size_t>(px.width) * px.height;
  if (keep_channels) {
    image.channels = px.channels;
    image.data = px.bytes;
    return image;
  }
  // Colour: RGB, grey expanded, alpha dropped.
  image.channels = 3;
  image.data.resize(n * 3);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char* s = px.bytes.data() + i * px.channels;
    for (int c = 0; c < 3; ++c) image.data[3 * i + c] = px.channels >= 3 ? s[c] : s[0];
  }
  return image;
}

ImageU16 ReadU16(std::FILE* f, std::uint64_t size, const std::string& name) {
  Require(!IsJpeg(f), name, ": a JPEG cannot hold 16-bit depth");
  const PngPixels px = PngPixelsFrom(f, size, name, true);
  Require(px.channels == 1, name, ": expected a single-channel PNG, got ", px.channels, " channels");
  ImageU16 image(px.width, px.height, 1);
  if (px.bit_depth == 16) {
    std::memcpy(image.data.data(), px.bytes.data(), image.data.size() * 2);
  } else {
    for (std::size_t i = 0; i < image.data.size(); ++i) image.data[i] = px.bytes[i];
  }
  return image;
}

// A read-only stream over `bytes` (POSIX fmemopen: the file readers run unchanged on memory).
FilePtr OpenMemory(const std::string& bytes, const std::string& name) {
  Require(!bytes.empty(), name, ": empty image (0 bytes)");
  FilePtr f(fmemopen(const_cast<char*>(bytes.data()), bytes.size(), "rb"));
  Require(f != nullptr, name, ": cannot open the image in memory");
  return f;
}

// Runs write(FILE*) on a growing memory stream (POSIX open_memstream) and returns the bytes.
template <class Write>
std::string WriteToMemory(Write write) {
  char* buffer = nullptr;
  std::size_t size = 0;
  std::FILE* f = open_memstream(&buffer, &size);
  Require(f != nullptr, "cannot open a memory stream for encoding");
  bool ok = false;
  try {
    ok = write(f);
  } catch (...) {
    std::fclose(f);
    std::free(buffer);
    throw;
  }
  std::fclose(f);
  std::string bytes = ok ? std::string(buffer, size) : std::string();
  std::free(buffer);
  return bytes;
}

bool DecodePngInfo(std::FILE* file, ImageInfo* out, PngErrorState* state) {
  return RunPngRead(file, state, [&](png_structp png, png_infop info) {
    out->format = "png";
    out->width = static_cast<int>(png_get_image_width(png, info));
    out->height = static_cast<int>(png_get_image_height(png, info));
    out->bit_depth = png_get_bit_depth(png, info);
    const int type = png_get_color_type(png, info);
    out->palette = type == PNG_COLOR_TYPE_PALETTE;
    const bool trns = png_get_valid(png, info, PNG_INFO_tRNS) != 0;
    out->channels = out->palette ? (trns ? 4 : 3) : png_get_channels(png, info);
    return true;
  });
}

bool DecodeJpegInfo(std::FILE* file, ImageInfo* out, JpegError* err) {
  jpeg_decompress_struct cinfo;
  return RunJpeg(&cinfo, err, [&](jpeg_decompress_struct* ci) {
    jpeg_stdio_src(ci, file);
    jpeg_read_header(ci, TRUE);
    out->format = "jpeg";
    out->width = static_cast<int>(ci->image_width);
    out->height = static_cast<int>(ci->image_height);
    out->channels = ci->num_components;
    out->bit_depth = ci->data_precision;
  });
}

}  // namespace

namespace {
ImageInfo InfoFrom(std::FILE* f, const std::string& name) {
  ImageInfo info;
  if (IsJpeg(f)) {
    auto err = std::make_unique<JpegError>();
    if (!DecodeJpegInfo(f, &info, err.get())) Fail(name, ": cannot read JPEG header: ", err->message);
    return info;
  }
  unsigned char sig[8] = {0};
  Require(std::fread(sig, 1, 8, f) == 8 && png_sig_cmp(sig, 0, 8) == 0, name,
          ": neither a PNG nor a JPEG file (bad signature)");
  std::rewind(f);
  auto state = std::make_unique<PngErrorState>();
  if (!DecodePngInfo(f, &info, state.get())) Fail(name, ": cannot read PNG header: ", state->message);
  return info;
}
}  // namespace

ImageInfo ReadImageInfo(const std::string& path) {
  Require(io_detail::IsFile(path), path, ": cannot open image (no such file)");
  FilePtr f = OpenOrFail(path, "rb");
  return InfoFrom(f.get(), path);
}

ImageInfo DecodeImageInfo(const std::string& bytes, const std::string& name) {
  FilePtr f = OpenMemory(bytes, name);
  return InfoFrom(f.get(), name);
}

ImageU8 ReadImageU8(const std::string& path, bool keep_channels) {
  Require(io_detail::IsFile(path), path, ": cannot open image (no such file)");
  const std::int64_t size = io_detail::FileSize(path);
  FilePtr f = OpenOrFail(path, "rb");
  return ReadU8(f.get(), static_cast<std::uint64_t>(size), path, keep_channels);
}

ImageU16 ReadImageU16(const std::string& path) {
  Require(io_detail::IsFile(path), path, ": cannot open image (no such file)");
  const std::int64_t size = io_detail::FileSize(path);
  FilePtr f = OpenOrFail(path, "rb");
  return ReadU16(f.get(), static_cast<std::uint64_t>(size), path);
}

ImageU8 ReadTextureU8(const std::string& path) {
  const ImageU8 raw = ReadImageU8(path, true);
  if (raw.channels == 3 || raw.channels == 4) return raw;
  const bool alpha = raw.channels == 2;
  ImageU8 out(raw.width, raw.height, alpha ? 4 : 3);
  const std::size_t n = static_cast<std::size_t>(raw.width) * raw.height;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* s = raw.data.data() + i * raw.channels;
    for (int c = 0; c < 3; ++c) out.data[i * out.channels + c] = s[0];
    if (alpha) out.data[i * 4 + 3] = s[1];
  }
  return out;
}

ImageU8 DecodeImageU8(const std::string& bytes, const std::string& name, bool keep_channels) {
  FilePtr f = OpenMemory(bytes, name);
  return ReadU8(f.get(), bytes.size(), name, keep_channels);
}

ImageU16 DecodeImageU16(const std::string& bytes, const std::string& name) {
  FilePtr f = OpenMemory(bytes, name);
  return ReadU16(f.get(), bytes.size(), name);
}

namespace {
template <typename T>
std::string EncodePngImpl(const Image<T>& image, int bit_depth) {
  Require(!image.Empty() && image.channels >= 1 && image.channels <= 4 &&
              image.data.size() == static_cast<std::size_t>(image.width) * image.height * image.channels,
          "EncodePng: an empty or inconsistent image (", image.width, "x", image.height, "x", image.channels, ")");
  auto state = std::make_unique<PngErrorState>();
  std::vector<png_bytep> rows;
  std::string bytes = WriteToMemory([&](std::FILE* f) {
    return EncodePng(f, image.width, image.height, image.channels, bit_depth,
                     reinterpret_cast<const unsigned char*>(image.data.data()), state.get(), &rows);
  });
  Require(!bytes.empty(), "EncodePng: ", state->message);
  return bytes;
}
}  // namespace

std::string EncodePng(const ImageU8& image) { return EncodePngImpl(image, 8); }

std::string EncodePng(const ImageU16& image) {
  Require(image.channels == 1, "EncodePng: 16-bit PNGs are written with 1 channel, got ", image.channels);
  return EncodePngImpl(image, 16);
}

std::string EncodeJpeg(const ImageU8& image, int quality) {
  Require(!image.Empty() && (image.channels == 1 || image.channels == 3) &&
              image.data.size() == static_cast<std::size_t>(image.width) * image.height * image.channels,
          "EncodeJpeg: an empty or inconsistent image (", image.width, "x", image.height, "x", image.channels, ")");
  Require(quality >= 1 && quality <= 100, "EncodeJpeg: quality must be in [1, 100], got ", quality);
  auto err = std::make_unique<JpegError>();
  std::string bytes = WriteToMemory([&](std::FILE* f) { return EncodeJpeg(f, image, quality, err.get()); });
  Require(!bytes.empty(), "EncodeJpeg: ", err->message);
  return bytes;
}

void WritePng(const std::string& path, const ImageU8& image) {
  Require(image.channels >= 1 && image.channels <= 4, path, ": cannot write ", image.channels, " channels");
  WritePngImpl(path, image, 8);
}

void WritePng(const std::string& path, const ImageU16& image) {
  Require(image.channels == 1, path, ": 16-bit PNGs are written with 1 channel, got ", image.channels);
  WritePngImpl(path, image, 16);
}

void WriteJpeg(const std::string& path, const ImageU8& image, int quality) {
  Require(!image.Empty(), path, ": cannot write an empty image");
  Require(image.channels == 1 || image.channels == 3, path, ": JPEG needs 1 or 3 channels, got ", image.channels);
  Require(image.data.size() == static_cast<std::size_t>(image.width) * image.height * image.channels, path,
          ": image data size does not match its size");
  Require(quality >= 1 && quality <= 100, path, ": JPEG quality must be in [1, 100], got ", quality);
  FilePtr f = OpenOrFail(path, "wb");
  auto err = std::make_unique<JpegError>();
  if (!EncodeJpeg(f.get(), image, quality, err.get())) Fail(path, ": cannot write JPEG: ", err->message);
  std::FILE* raw = f.release();
  Require(std::fclose(raw) == 0, path, ": write failed on close");
}

ImageF DepthFromRaw(const ImageU16& raw, double depth_scale) {
  Require(std::isfinite(depth_scale) && depth_scale > 0, "DepthFromRaw: depth_scale must be positive, got ",
          depth_scale);
  Require(raw.channels == 1, "DepthFromRaw: depth must have 1 channel, got ", raw.channels);
  ImageF depth(raw.width, raw.height, 1);
  const double k = depth_scale / 1000.0;
  for (std::size_t i = 0; i < raw.data.size(); ++i) depth.data[i] = static_cast<float>(raw.data[i] * k);
  return depth;
}

ImageU16 DepthToRaw(const ImageF& depth, double depth_scale) {
  Require(std::isfinite(depth_scale) && depth_scale > 0, "DepthToRaw: depth_scale must be positive, got ",
          depth_scale);
  Require(depth.channels == 1, "DepthToRaw: depth must have 1 channel, got ", depth.channels);
  ImageU16 raw(depth.width, depth.height, 1);
  const double k = 1000.0 / depth_scale;
  for (std::size_t i = 0; i < depth.data.size(); ++i) {
    const float z = depth.data[i];
    if (!(z > 0) || !std::isfinite(z)) continue;
    const double v = std::round(z * k);
    if (v > 65535.0) {
      Fail("DepthToRaw: depth ", z, " m at pixel ", i % depth.width, ",", i / depth.width,
           " does not fit 16 bits with depth_scale ", depth_scale, " (max ", 65535.0 / k, " m)");
    }
    raw.data[i] = static_cast<std::uint16_t>(v);
  }
  return raw;
}

RgbdFrame ReadRgbdFrame(const std::string& color_path, const std::string& depth_path, const Intrinsics& intrinsics,
                        double depth_scale) {
  const std::string files = color_path.empty() ? depth_path : color_path + " + " + depth_path;
  const std::string k = intrinsics.Check();
  Require(k.empty(), files, ": camera intrinsics are invalid: ", k);
  Require(!depth_path.empty(), files, ": a depth image path is required");
  RgbdFrame frame;
  frame.intrinsics = intrinsics;
  frame.depth = DepthFromRaw(ReadImageU16(depth_path), depth_scale);
  if (!color_path.empty()) frame.color = ReadImageU8(color_path);
  const std::string why = frame.Check();
  Require(why.empty(), files, ": ", why);
  return frame;
}

}  // namespace pickpose
