// pickpose/io/image_io.h: PNG (8/16-bit, grey/RGB/RGBA) and JPEG images, and depth conversion.
//
// BOP depth PNGs store z along the optical axis in units of depth_scale millimetres
// (value * depth_scale = mm); 0 = no measurement.
#pragma once

#include <string>

#include "pickpose/core/types.h"

namespace pickpose {

// What an image file holds, from its header only (for `pickpose info`).
struct ImageInfo {
  std::string format;  // "png" or "jpeg"
  int width = 0, height = 0;
  int channels = 0;    // as stored: 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA (palette PNGs: 3 or 4)
  int bit_depth = 0;   // bits per channel as stored (1, 2, 4, 8 or 16)
  bool palette = false;
};
ImageInfo ReadImageInfo(const std::string& path);
ImageInfo DecodeImageInfo(const std::string& bytes, const std::string& name);  // an image in memory

// 8-bit image from a PNG or JPEG (detected by content, not extension): colour files come back as 3-channel RGB (alpha dropped, grey expanded) unless
// keep_channels is true; masks are read with keep_channels = true (1 channel).
ImageU8 ReadImageU8(const std::string& path, bool keep_channels = false);
// A mesh's texture: 3-channel RGB, or 4-channel RGBA when the file has an alpha channel (grey
// expanded). Alpha 0 marks texels of unknown colour (lpppf/capture_scan.h: faces a capture did
// not see); patch codes treat them as off the surface.
ImageU8 ReadTextureU8(const std::string& path);
// 16-bit single-channel PNG (8-bit files are widened). Throws for multi-channel files.
ImageU16 ReadImageU16(const std::string& path);
// The same readers on an image held in memory (e.g. a request's upload); `name` labels errors.
ImageU8 DecodeImageU8(const std::string& bytes, const std::string& name, bool keep_channels = false);
ImageU16 DecodeImageU16(const std::string& bytes, const std::string& name);
// In-memory encodings (the server's page shows the latest frame as JPEG).
std::string EncodePng(const ImageU8& image);
std::string EncodePng(const ImageU16& image);  // 1 channel (depth)
std::string EncodeJpeg(const ImageU8& image, int quality = 90);
void WritePng(const std::string& path, const ImageU8& image);   // 1, 3 or 4 channels
void WritePng(const std::string& path, const ImageU16& image);  // 1 channel
// Baseline JPEG (1 or 3 channels), quality 1-100; deterministic for the same input.
void WriteJpeg(const std::string& path, const ImageU8& image, int quality = 95);

// Metric depth (metres) from a raw 16-bit depth image: z = value * depth_scale / 1000.
ImageF DepthFromRaw(const ImageU16& raw, double depth_scale = 1.0);
// Raw 16-bit depth from metres: value = round(z * 1000 / depth_scale); 0 for z <= 0 or
// non-finite; throws Error when a depth does not fit 16 bits.
ImageU16 DepthToRaw(const ImageF& depth, double depth_scale = 1.0);

// Reads colour (may be empty path), depth and checks sizes against the intrinsics; the result
// passes RgbdFrame::Check() or an Error names the problem and the files.
RgbdFrame ReadRgbdFrame(const std::string& color_path, const std::string& depth_path,
                        const Intrinsics& intrinsics, double depth_scale = 1.0);

}  // namespace pickpose
