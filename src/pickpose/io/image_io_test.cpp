#include "pickpose/io/image_io.h"

#include <gtest/gtest.h>
#include <png.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/io/test_util.h"

namespace pickpose {
namespace {

using testing::Exists;
using testing::TempDir;
using testing::WriteText;

const std::string kData = PICKPOSE_SHARED_DATA;

ImageU8 Pattern(int w, int h, int c) {
  ImageU8 im(w, h, c);
  for (std::size_t i = 0; i < im.data.size(); ++i) im.data[i] = static_cast<std::uint8_t>((i * 37 + i / 7) & 255);
  return im;
}

TEST(Png, EightBitRoundTripAllChannelCounts) {
  TempDir dir;
  for (int c : {1, 3, 4}) {
    const ImageU8 im = Pattern(13, 7, c);
    const std::string path = dir.File("p" + std::to_string(c) + ".png");
    WritePng(path, im);
    const ImageU8 kept = ReadImageU8(path, true);
    EXPECT_EQ(kept.channels, c);
    EXPECT_EQ(kept.data, im.data);
    const ImageU8 rgb = ReadImageU8(path);
    ASSERT_EQ(rgb.channels, 3);
    EXPECT_EQ(rgb.width, 13);
    EXPECT_EQ(rgb.height, 7);
    for (int v = 0; v < 7; ++v)
      for (int u = 0; u < 13; ++u)
        for (int k = 0; k < 3; ++k) EXPECT_EQ(rgb.At(u, v, k), im.At(u, v, c == 1 ? 0 : k));
  }
}

TEST(Png, SixteenBitRoundTripIsExact) {
  TempDir dir;
  ImageU16 im(17, 5, 1);
  for (std::size_t i = 0; i < im.data.size(); ++i) im.data[i] = static_cast<std::uint16_t>(i * 3851 + 1);
  im.data[0] = 65535;
  im.data[1] = 0;
  WritePng(dir.File("d.png"), im);
  const ImageU16 back = ReadImageU16(dir.File("d.png"));
  EXPECT_EQ(back.width, 17);
  EXPECT_EQ(back.data, im.data);
  // 8-bit files widen; multi-channel files are refused.
  WritePng(dir.File("g.png"), Pattern(4, 4, 1));
  const ImageU16 wide = ReadImageU16(dir.File("g.png"));
  EXPECT_EQ(wide.data[5], Pattern(4, 4, 1).data[5]);
  WritePng(dir.File("rgb.png"), Pattern(4, 4, 3));
  EXPECT_ERROR_WITH(ReadImageU16(dir.File("rgb.png")), "single-channel");
}

// A PNG written with libpng directly (palette or low bit depth grey) to test expansion.
void WriteRawPng(const std::string& path, int w, int h, int bit_depth, int color_type,
                 const std::vector<png_color>& palette, const std::vector<unsigned char>& trns,
                 const std::vector<std::vector<unsigned char>>& rows) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_init_io(png, f);
  png_set_IHDR(png, info, w, h, bit_depth, color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (!palette.empty()) png_set_PLTE(png, info, palette.data(), static_cast<int>(palette.size()));
  if (!trns.empty()) png_set_tRNS(png, info, trns.data(), static_cast<int>(trns.size()), nullptr);
  png_write_info(png, info);
  for (const auto& r : rows) png_write_row(png, r.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

TEST(Png, PaletteAndLowBitDepthAreExpanded) {
  TempDir dir;
  // 4 x 1 palette image, 2 bits per index: indices 0 1 2 3 packed in one byte.
  const std::vector<png_color> pal = {{10, 20, 30}, {40, 50, 60}, {70, 80, 90}, {200, 210, 220}};
  WriteRawPng(dir.File("pal.png"), 4, 1, 2, PNG_COLOR_TYPE_PALETTE, pal, {}, {{0x1B}});
  const ImageU8 rgb = ReadImageU8(dir.File("pal.png"));
  ASSERT_EQ(rgb.channels, 3);
  EXPECT_EQ(rgb.At(1, 0, 1), 50);
  EXPECT_EQ(rgb.At(3, 0, 2), 220);
  const ImageInfo info = ReadImageInfo(dir.File("pal.png"));
  EXPECT_TRUE(info.palette);
  EXPECT_EQ(info.bit_depth, 2);
  // With tRNS the palette gains alpha: keep_channels gives RGBA, colour reading drops it.
  WriteRawPng(dir.File("palt.png"), 4, 1, 2, PNG_COLOR_TYPE_PALETTE, pal, {255, 0, 128, 255}, {{0x1B}});
  const ImageU8 rgba = ReadImageU8(dir.File("palt.png"), true);
  ASSERT_EQ(rgba.channels, 4);
  EXPECT_EQ(rgba.At(1, 0, 3), 0);
  EXPECT_EQ(ReadImageU8(dir.File("palt.png")).At(2, 0, 0), 70);
  // 1-bit grey mask: 8 pixels 10110000 -> 255 0 255 255 0 0 0 0.
  WriteRawPng(dir.File("bits.png"), 8, 1, 1, PNG_COLOR_TYPE_GRAY, {}, {}, {{0xB0}});
  const ImageU8 mask = ReadImageU8(dir.File("bits.png"), true);
  ASSERT_EQ(mask.channels, 1);
  EXPECT_EQ(mask.data, (std::vector<std::uint8_t>{255, 0, 255, 255, 0, 0, 0, 0}));
  // A 16-bit RGB file read as 8-bit keeps the high byte.
  std::vector<unsigned char> row16 = {0x12, 0x34, 0xAB, 0xCD, 0xFF, 0xFF};
  WriteRawPng(dir.File("rgb16.png"), 1, 1, 16, PNG_COLOR_TYPE_RGB, {}, {}, {row16});
  const ImageU8 c8 = ReadImageU8(dir.File("rgb16.png"));
  EXPECT_NEAR(c8.At(0, 0, 0), 0x12, 1);
  EXPECT_NEAR(c8.At(0, 0, 1), 0xAB, 1);
  EXPECT_EQ(c8.At(0, 0, 2), 0xFF);
}

TEST(Png, InfoFromHeader) {
  TempDir dir;
  WritePng(dir.File("rgba.png"), Pattern(5, 3, 4));
  const ImageInfo a = ReadImageInfo(dir.File("rgba.png"));
  EXPECT_EQ(a.format, "png");
  EXPECT_EQ(a.width, 5);
  EXPECT_EQ(a.height, 3);
  EXPECT_EQ(a.channels, 4);
  EXPECT_EQ(a.bit_depth, 8);
  WritePng(dir.File("d.png"), ImageU16(2, 2, 1, 5));
  EXPECT_EQ(ReadImageInfo(dir.File("d.png")).bit_depth, 16);
  WriteJpeg(dir.File("c.jpg"), Pattern(6, 4, 3));
  const ImageInfo j = ReadImageInfo(dir.File("c.jpg"));
  EXPECT_EQ(j.format, "jpeg");
  EXPECT_EQ(j.channels, 3);
  EXPECT_EQ(j.width, 6);
  WriteText(dir.File("x.png"), "garbage!");
  EXPECT_ERROR_WITH(ReadImageInfo(dir.File("x.png")), "x.png");
}

TEST(Png, BadFiles) {
  TempDir dir;
  const std::string p = dir.File("bad.png");
  EXPECT_ERROR_WITH(ReadImageU8(dir.File("none.png")), "none.png");
  WriteText(p, "not a png at all");
  EXPECT_ERROR_WITH(ReadImageU8(p), "not a PNG");
  WritePng(dir.File("ok.png"), Pattern(64, 64, 3));
  const std::string full = testing::ReadText(dir.File("ok.png"));
  for (std::size_t cut : {std::size_t{8}, std::size_t{20}, std::size_t{40}, full.size() / 2, full.size() - 13}) {
    WriteText(p, full.substr(0, cut));
    EXPECT_ERROR_WITH(ReadImageU8(p), p);
  }
  // A header claiming 60000 x 60000 pixels in a tiny file fails before allocating.
  std::string lying = full.substr(0, 33);
  auto put_be = [&](std::size_t at, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) lying[at + k] = static_cast<char>((v >> (24 - 8 * k)) & 255);
  };
  put_be(16, 60000);
  put_be(20, 60000);
  WriteText(p, lying + full.substr(33));
  EXPECT_THROW(ReadImageU8(p), Error);
  EXPECT_ERROR_WITH(WritePng(dir.File("e.png"), ImageU8()), "empty");
  EXPECT_ERROR_WITH(WritePng(dir.File("nodir/e.png"), Pattern(2, 2, 1)), "nodir");
}

TEST(Jpeg, WriteAndReadBack) {
  TempDir dir;
  ImageU8 im(32, 16, 3);
  for (int v = 0; v < 16; ++v)
    for (int u = 0; u < 32; ++u) {
      im.At(u, v, 0) = static_cast<std::uint8_t>(u * 8);
      im.At(u, v, 1) = static_cast<std::uint8_t>(v * 16);
      im.At(u, v, 2) = 100;
    }
  WriteJpeg(dir.File("a.jpg"), im, 95);
  const ImageU8 back = ReadImageU8(dir.File("a.jpg"));
  ASSERT_EQ(back.width, 32);
  ASSERT_EQ(back.height, 16);
  ASSERT_EQ(back.channels, 3);
  double err = 0;
  for (std::size_t i = 0; i < im.data.size(); ++i) err += std::abs(int(im.data[i]) - int(back.data[i]));
  EXPECT_LT(err / im.data.size(), 4.0);  // lossy but close
  WriteJpeg(dir.File("g.jpg"), Pattern(8, 8, 1), 90);
  EXPECT_EQ(ReadImageU8(dir.File("g.jpg"), true).channels, 1);
  EXPECT_EQ(ReadImageU8(dir.File("g.jpg")).channels, 3);
  const std::string full = testing::ReadText(dir.File("a.jpg"));
  WriteText(dir.File("cut.jpg"), full.substr(0, full.size() / 2));
  EXPECT_ERROR_WITH(ReadImageU8(dir.File("cut.jpg")), "cut.jpg");
  EXPECT_ERROR_WITH(ReadImageU16(dir.File("a.jpg")), "16-bit");
}

// Cut inside the header (libjpeg's error exit, a longjmp), in the scan data and before the end
// marker (libjpeg's warnings): always a pickpose::Error naming the file, never a crash.
TEST(Jpeg, TruncatedFileGivesAnErrorNamingIt) {
  TempDir dir;
  WriteJpeg(dir.File("ok.jpg"), Pattern(40, 24, 3), 90);
  const std::string full = testing::ReadText(dir.File("ok.jpg"));
  const std::string p = dir.File("trunc.jpg");
  for (std::size_t cut : {std::size_t{3}, std::size_t{20}, std::size_t{100}, full.size() / 2, full.size() - 2}) {
    WriteText(p, full.substr(0, cut));
    EXPECT_ERROR_WITH(ReadImageU8(p), "trunc.jpg: ");
  }
  WriteText(p, full.substr(0, 20));
  EXPECT_ERROR_WITH(ReadImageInfo(p), "trunc.jpg: cannot read JPEG header: ");
  WriteText(p, full.substr(0, full.size() / 2));
  EXPECT_ERROR_WITH(ReadImageU8(p), "trunc.jpg: corrupt or truncated JPEG: ");
  EXPECT_EQ(ReadImageInfo(p).width, 40);  // the header alone is intact
}

// The in-memory readers are the file readers on a memory stream: the same pixels, the same refusals.
TEST(Memory, DecodeMatchesFilesAndRefusesGarbage) {
  TempDir dir;
  const ImageU8 rgb = Pattern(17, 9, 3);
  const std::string png = EncodePng(rgb);
  EXPECT_EQ(DecodeImageU8(png, "png").data, rgb.data);
  WritePng(dir.File("a.png"), rgb);
  EXPECT_EQ(DecodeImageU8(png, "png").data, ReadImageU8(dir.File("a.png")).data);
  const std::string jpeg = EncodeJpeg(rgb, 95);
  WriteJpeg(dir.File("a.jpg"), rgb, 95);
  EXPECT_EQ(DecodeImageU8(jpeg, "jpeg").data, ReadImageU8(dir.File("a.jpg")).data);
  ImageU16 depth(5, 4, 1);
  for (std::size_t i = 0; i < depth.data.size(); ++i) depth.data[i] = static_cast<std::uint16_t>(1000 + 97 * i);
  WritePng(dir.File("d.png"), depth);
  EXPECT_EQ(DecodeImageU16(testing::ReadText(dir.File("d.png")), "depth").data, depth.data);
  const auto message = [](auto f) { return testing::ErrorMessage(f); };
  EXPECT_NE(message([] { DecodeImageU8("", "field 'color'"); }).find("field 'color': empty image"), std::string::npos);
  EXPECT_NE(message([] { DecodeImageU8("not an image at all", "field 'color'"); }).find("field 'color': not a PNG"),
            std::string::npos);
  EXPECT_NE(message([&] { DecodeImageU16(jpeg, "field 'depth'"); }).find("a JPEG cannot hold 16-bit depth"),
            std::string::npos);
  EXPECT_NE(message([&] { DecodeImageU8(png.substr(0, png.size() / 2), "half"); }).find("half: cannot read PNG"),
            std::string::npos);
}

TEST(Depth, RawConversionsRoundTrip) {
  ImageU16 raw(3, 1, 1);
  raw.data = {0, 1000, 65535};
  const ImageF z = DepthFromRaw(raw, 0.1);
  EXPECT_FLOAT_EQ(z.data[0], 0.0f);
  EXPECT_FLOAT_EQ(z.data[1], 0.1f);
  EXPECT_EQ(DepthToRaw(z, 0.1).data, raw.data);
  ImageF bad(2, 1, 1);
  bad.data = {std::nanf(""), -1.0f};
  EXPECT_EQ(DepthToRaw(bad).data, (std::vector<std::uint16_t>{0, 0}));
  bad.data = {70.0f, 0.0f};
  EXPECT_ERROR_WITH(DepthToRaw(bad), "16 bits");
  EXPECT_THROW(DepthFromRaw(raw, 0.0), Error);
}

Intrinsics Camera(int w, int h) {
  Intrinsics k;
  k.width = w;
  k.height = h;
  k.fx = k.fy = 500;
  k.cx = w / 2.0;
  k.cy = h / 2.0;
  return k;
}

TEST(Rgbd, ReadFrameChecksSizes) {
  TempDir dir;
  ImageU16 depth(8, 6, 1, 1234);
  WritePng(dir.File("depth.png"), depth);
  WritePng(dir.File("rgb.png"), Pattern(8, 6, 3));
  WritePng(dir.File("small.png"), Pattern(4, 6, 3));
  const RgbdFrame f = ReadRgbdFrame(dir.File("rgb.png"), dir.File("depth.png"), Camera(8, 6), 1.0);
  EXPECT_TRUE(f.Check().empty());
  EXPECT_FLOAT_EQ(f.depth.At(3, 3), 1.234f);
  EXPECT_EQ(f.color.channels, 3);
  const RgbdFrame d = ReadRgbdFrame("", dir.File("depth.png"), Camera(8, 6));
  EXPECT_TRUE(d.color.Empty());
  EXPECT_ERROR_WITH(ReadRgbdFrame(dir.File("small.png"), dir.File("depth.png"), Camera(8, 6)), "small.png");
  EXPECT_ERROR_WITH(ReadRgbdFrame(dir.File("rgb.png"), dir.File("depth.png"), Camera(640, 480)), "640x480");
  Intrinsics wrong = Camera(8, 6);
  wrong.fx = -1;
  EXPECT_ERROR_WITH(ReadRgbdFrame(dir.File("rgb.png"), dir.File("depth.png"), wrong), "intrinsics");
  EXPECT_ERROR_WITH(ReadRgbdFrame(dir.File("rgb.png"), dir.File("rgb.png"), Camera(8, 6)), "single-channel");
}

TEST(Real, PalletizerCapture) {
  const std::string dir = kData + "/palletizer/small_box";
  if (!Exists(dir + "/raw_depth.png")) GTEST_SKIP() << dir << " absent";
  const RgbdFrame f = ReadRgbdFrame(dir + "/color_image.png", dir + "/raw_depth.png", Camera(640, 480), 1.0);
  EXPECT_EQ(f.depth.width, 640);
  float zmax = 0;
  for (float z : f.depth.data) zmax = std::max(zmax, z);
  EXPECT_GT(zmax, 0.3f);  // a pallet a metre or so from the camera, in metres
  EXPECT_LT(zmax, 10.0f);
}

}  // namespace
}  // namespace pickpose
