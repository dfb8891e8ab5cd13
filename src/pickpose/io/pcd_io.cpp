// PCD v0.7 reader and writer (PCL's "The PCD file format"), written by hand. binary_compressed
// stores the data field-major (all x, then all y, ...) compressed with LZF (Lehmann 2000).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

extern "C" {
#include <lzf.h>
}

#include "pickpose/core/error.h"
#include "pickpose/io/file_util.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/mesh_util.h"

namespace pickpose {
namespace {

using io_detail::ParseDouble;
using io_detail::ParseInt64;

// LZF encodes at most 264 bytes of output per 3 bytes of back-reference: a stream cannot
// expand more than about 88 times, so larger claims are lies we reject before allocating.
constexpr std::uint64_t kLzfMaxRatio = 100;

struct PcdField {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  std::size_t offset = 0;  // bytes from the start of a point (binary)
};

struct PcdHeader {
  std::vector<PcdField> fields;
  std::int64_t width = -1, height = -1, points = -1;
  std::string data;
  std::size_t data_offset = 0;
  std::size_t point_size = 0;
  std::size_t values_per_point = 0;
  int Find(std::initializer_list<const char*> names) const {
    for (const char* n : names)
      for (std::size_t i = 0; i < fields.size(); ++i)
        if (fields[i].name == n) return static_cast<int>(i);
    return -1;
  }
};

PcdHeader ParseHeader(const std::string& bytes, const std::string& path) {
  PcdHeader h;
  std::vector<std::string_view> sizes, types, counts;
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < bytes.size() && h.data.empty()) {
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) eol = bytes.size();
    std::string_view line(bytes.data() + pos, eol - pos);
    pos = std::min(eol + 1, bytes.size());
    ++line_no;
    Require(line_no < 1000, path, ": no DATA line in the first 1000 lines (not a PCD file?)");
    if (!line.empty() && line[0] == '#') continue;
    const auto tok = io_detail::SplitWhitespace(line);
    if (tok.empty()) continue;
    const std::string key(tok[0]);
    const std::vector<std::string_view> rest(tok.begin() + 1, tok.end());
    auto count_value = [&](std::int64_t* out) {
      Require(rest.size() == 1 && ParseInt64(rest[0], out) && *out >= 0, path, ": header ", key,
              " must be one non-negative integer that fits 64 bits");
    };
    if (key == "VERSION" || key == "VIEWPOINT") {
      continue;
    } else if (key == "FIELDS" || key == "COLUMNS") {
      for (auto t : rest) h.fields.push_back(PcdField{std::string(t)});
    } else if (key == "SIZE") {
      sizes = rest;
    } else if (key == "TYPE") {
      types = rest;
    } else if (key == "COUNT") {
      counts = rest;
    } else if (key == "WIDTH") {
      count_value(&h.width);
    } else if (key == "HEIGHT") {
      count_value(&h.height);
    } else if (key == "POINTS") {
      count_value(&h.points);
    } else if (key == "DATA") {
      Require(rest.size() == 1, path, ": malformed DATA line");
      h.data = std::string(rest[0]);
      Require(h.data == "ascii" || h.data == "binary" || h.data == "binary_compressed", path,
              ": unknown PCD data format '", h.data, "'");
    } else {
      Fail(path, ": header line ", line_no, ": unknown PCD keyword '", key, "' (not a PCD file?)");
    }
  }
  Require(!h.data.empty(), path, ": header has no DATA line (truncated or not a PCD file)");
  Require(!h.fields.empty(), path, ": header has no FIELDS");
  Require(sizes.size() == h.fields.size() && types.size() == h.fields.size(), path, ": header has ",
          h.fields.size(), " FIELDS but ", sizes.size(), " SIZE and ", types.size(), " TYPE entries");
  Require(counts.empty() || counts.size() == h.fields.size(), path, ": header has ", h.fields.size(),
          " FIELDS but ", counts.size(), " COUNT entries");
  Require(h.width >= 0 && h.height >= 0, path, ": header lacks WIDTH or HEIGHT");
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    PcdField& f = h.fields[i];
    std::int64_t size = 0, count = 1;
    Require(ParseInt64(sizes[i], &size) && (size == 1 || size == 2 || size == 4 || size == 8), path,
            ": field ", f.name, " has SIZE '", std::string(sizes[i]), "' (1, 2, 4 or 8 expected)");
    Require(types[i].size() == 1 && std::string("FIU").find(types[i][0]) != std::string::npos, path,
            ": field ", f.name, " has TYPE '", std::string(types[i]), "' (F, I or U expected)");
    if (!counts.empty()) {
      Require(ParseInt64(counts[i], &count) && count >= 1 && count <= 1000000, path, ": field ", f.name,
              " has COUNT '", std::string(counts[i]), "'");
    }
    f.size = static_cast<int>(size);
    f.type = types[i][0];
    f.count = static_cast<int>(count);
    Require(f.type != 'F' || f.size == 4 || f.size == 8, path, ": field ", f.name, " is a float of ", f.size, " bytes");
    f.offset = h.point_size;
    h.point_size += static_cast<std::size_t>(f.size) * f.count;
    h.values_per_point += static_cast<std::size_t>(f.count);
  }
  if (h.points < 0) h.points = h.width * h.height;
  if (h.height != 0 && h.width > std::numeric_limits<std::int64_t>::max() / h.height) {
    Fail(path, ": WIDTH ", h.width, " times HEIGHT ", h.height, " overflows");
  }
  Require(h.width * h.height == h.points, path, ": WIDTH ", h.width, " x HEIGHT ", h.height,
          " does not equal POINTS ", h.points);
  h.data_offset = pos;

  // Size check before any allocation.
  const auto available = static_cast<std::uint64_t>(bytes.size() - h.data_offset);
  const auto points = static_cast<std::uint64_t>(h.points);
  std::uint64_t per = h.point_size, room = available;  // binary: exact bytes
  if (h.data == "ascii") {
    per = 2 * h.values_per_point;  // one character and one separator per value
    room = available + 1;          // the last value may lack its newline
  } else if (h.data == "binary_compressed") {
    room = available * kLzfMaxRatio + 1024;  // what LZF can expand the rest of the file to
  }
  if (points > room / per) {
    Fail(path, ": header claims ", h.points, " points (at least ", static_cast<long double>(points) * per,
         " bytes) but the file has only ", available, " bytes of data (size check before allocation)");
  }
  Require(h.points <= std::numeric_limits<int>::max(), path, ": ", h.points, " points exceed 2^31 - 1");
  return h;
}

std::uint32_t ReadU32(const char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  if (!io_detail::HostIsLittleEndian()) v = __builtin_bswap32(v);
  return v;
}

// One value of a field from its raw little-endian bytes.
double RawValue(const char* p, const PcdField& f) {
  unsigned char b[8];
  std::memcpy(b, p, f.size);
  if (!io_detail::HostIsLittleEndian()) std::reverse(b, b + f.size);
  if (f.type == 'F') {
    if (f.size == 4) { float v; std::memcpy(&v, b, 4); return v; }
    double v; std::memcpy(&v, b, 8); return v;
  }
  if (f.type == 'U') {
    switch (f.size) {
      case 1: return b[0];
      case 2: { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      case 4: { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      default: { std::uint64_t v; std::memcpy(&v, b, 8); return static_cast<double>(v); }
    }
  }
  switch (f.size) {
    case 1: { std::int8_t v; std::memcpy(&v, b, 1); return v; }
    case 2: { std::int16_t v; std::memcpy(&v, b, 2); return v; }
    case 4: { std::int32_t v; std::memcpy(&v, b, 4); return v; }
    default: { std::int64_t v; std::memcpy(&v, b, 8); return static_cast<double>(v); }
  }
}

// The packed colour 0x00RRGGBB (PCL's rgb / rgba) of a 4-byte field.
std::uint32_t RawColor(const char* p) { return ReadU32(p); }

Rgb8 Unpack(std::uint32_t c) {
  return Rgb8(static_cast<std::uint8_t>((c >> 16) & 255), static_cast<std::uint8_t>((c >> 8) & 255),
              static_cast<std::uint8_t>(c & 255));
}

}  // namespace

PointCloud ReadPcd(const std::string& path, double scale) {
  io_detail::RequireScale(scale, path);
  const std::string bytes = io_detail::ReadFileBytes(path);
  const PcdHeader h = ParseHeader(bytes, path);
  const int ix = h.Find({"x"}), iy = h.Find({"y"}), iz = h.Find({"z"});
  Require(ix >= 0 && iy >= 0 && iz >= 0, path, ": PCD has no x, y, z fields");
  const int inx = h.Find({"normal_x", "nx"}), iny = h.Find({"normal_y", "ny"}), inz = h.Find({"normal_z", "nz"});
  const int ic = h.Find({"rgb", "rgba"});
  const bool normals = inx >= 0 && iny >= 0 && inz >= 0;
  const bool colors = ic >= 0 && h.fields[ic].size == 4;
  const auto n = static_cast<std::size_t>(h.points);

  // Field-major blob for binary_compressed, point-major view for binary.
  std::string decompressed;
  const char* blob = bytes.data() + h.data_offset;
  const bool field_major = h.data == "binary_compressed";
  if (field_major) {
    const std::size_t available = bytes.size() - h.data_offset;
    Require(available >= 8, path, ": binary_compressed data lacks its 8-byte size header (truncated)");
    const std::uint32_t compressed = ReadU32(blob), uncompressed = ReadU32(blob + 4);
    const std::uint64_t expected = static_cast<std::uint64_t>(n) * h.point_size;
    Require(compressed <= available - 8, path, ": compressed size ", compressed, " exceeds the ",
            available - 8, " bytes left in the file (truncated)");
    Require(uncompressed == expected, path, ": uncompressed size ", uncompressed, " does not match ", n,
            " points of ", h.point_size, " bytes");
    Require(expected <= static_cast<std::uint64_t>(compressed) * kLzfMaxRatio + 1024, path,
            ": header claims ", expected, " bytes from ", compressed,
            " compressed bytes, more than LZF can expand (size check before allocation)");
    decompressed.resize(expected);
    if (expected > 0) {
      const unsigned got = lzf_decompress(blob + 8, compressed, decompressed.data(), static_cast<unsigned>(expected));
      Require(got == expected, path, ": LZF data is corrupt (decompressed ", got, " of ", expected, " bytes)");
    }
    blob = decompressed.data();
  }

  PointCloud cloud;
  cloud.width = static_cast<int>(h.width);
  cloud.height = static_cast<int>(h.height);
  cloud.points.resize(n);
  if (normals) cloud.normals.resize(n);
  if (colors) cloud.colors.resize(n);

  if (h.data == "ascii") {
    // Token offsets of each field's first value on a line.
    std::vector<std::size_t> first(h.fields.size());
    for (std::size_t f = 0, t = 0; f < h.fields.size(); ++f) { first[f] = t; t += h.fields[f].count; }
    const char* p = bytes.data() + h.data_offset;
    const char* end = bytes.data() + bytes.size();
    std::int64_t line = 0;
    for (std::size_t i = 0; i < n; ++i) {
      std::vector<std::string_view> tok;
      while (tok.empty()) {
        Require(p < end, path, ": file ends after ", i, " of ", n, " points (truncated)");
        const char* eol = static_cast<const char*>(std::memchr(p, '\n', end - p));
        if (!eol) eol = end;
        tok = io_detail::SplitWhitespace(std::string_view(p, eol - p));
        p = eol < end ? eol + 1 : end;
        ++line;
      }
      Require(tok.size() == h.values_per_point, path, ": point ", i, " (data line ", line, ") has ", tok.size(),
              " values but the FIELDS/COUNT need ", h.values_per_point);
      auto number = [&](int field) {
        double v;
        if (!ParseDouble(tok[first[field]], &v))
          Fail(path, ": point ", i, " (data line ", line, "): '", std::string(tok[first[field]]), "' is not a number");
        return v;
      };
      cloud.points[i] = Vec3f(number(ix) * scale, number(iy) * scale, number(iz) * scale);
      if (normals) cloud.normals[i] = Vec3f(number(inx), number(iny), number(inz));
      if (colors) {
        // PCL writes packed colours as unsigned integers; older files print the float's value.
        const std::string_view t = tok[first[ic]];
        std::int64_t u;
        std::uint32_t packed = 0;
        if (ParseInt64(t, &u) && u >= 0 && u <= 0xffffffffLL) {
          packed = static_cast<std::uint32_t>(u);
        } else {
          const float v = static_cast<float>(number(ic));
          std::memcpy(&packed, &v, 4);
        }
        cloud.colors[i] = Unpack(packed);
      }
    }
  } else {
    auto at = [&](int field, std::size_t i) {
      const PcdField& f = h.fields[field];
      return field_major ? blob + n * f.offset + i * f.size * f.count : blob + i * h.point_size + f.offset;
    };
    for (std::size_t i = 0; i < n; ++i) {
      cloud.points[i] = Vec3f(RawValue(at(ix, i), h.fields[ix]) * scale, RawValue(at(iy, i), h.fields[iy]) * scale,
                              RawValue(at(iz, i), h.fields[iz]) * scale);
      if (normals) {
        cloud.normals[i] = Vec3f(RawValue(at(inx, i), h.fields[inx]), RawValue(at(iny, i), h.fields[iny]),
                                 RawValue(at(inz, i), h.fields[inz]));
      }
      if (colors) cloud.colors[i] = Unpack(RawColor(at(ic, i)));
    }
  }
  // Normals: unit length; zero or non-finite ones become NaN (the invalid normal of
  // pickpose::geometry), as do those of NaN points.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (Vec3f& nrm : cloud.normals) {
    const float len = nrm.norm();
    if (std::isfinite(len) && len > 1e-12f) nrm /= len;
    else nrm.setConstant(nan);
  }
  return cloud;
}

FileSummary SummarizePcd(const std::string& path) {
  const std::string bytes = io_detail::ReadFileBytes(path);
  const PcdHeader h = ParseHeader(bytes, path);
  FileSummary s;
  s.format = "pcd " + h.data;
  s.num_points = h.points;
  s.width = static_cast<int>(h.width);
  s.height = static_cast<int>(h.height);
  for (const auto& f : h.fields) {
    std::string d = f.name + "(" + f.type + std::to_string(f.size) + (f.count > 1 ? "x" + std::to_string(f.count) : "") + ")";
    s.fields.push_back(d);
  }
  return s;
}

void WritePcd(const std::string& path, const PointCloud& cloud, PcdFormat format) {
  const std::size_t n = cloud.size();
  const bool normals = cloud.HasNormals(), colors = cloud.HasColors();
  Require(cloud.normals.empty() || normals, path, ": cloud has ", cloud.normals.size(), " normals for ", n, " points");
  Require(cloud.colors.empty() || colors, path, ": cloud has ", cloud.colors.size(), " colours for ", n, " points");
  Require(n <= static_cast<std::size_t>(std::numeric_limits<int>::max()), path, ": too many points");
  const bool organized = cloud.Organized();
  const std::size_t width = organized ? cloud.width : n, height = organized ? cloud.height : 1;
  const int nfloat = 3 + (normals ? 3 : 0);
  const std::size_t point_size = nfloat * 4 + (colors ? 4 : 0);

  std::ostringstream head;
  head << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z";
  if (normals) head << " normal_x normal_y normal_z";
  if (colors) head << " rgba";
  head << "\nSIZE";
  for (int k = 0; k < nfloat + (colors ? 1 : 0); ++k) head << " 4";
  head << "\nTYPE";
  for (int k = 0; k < nfloat; ++k) head << " F";
  if (colors) head << " U";
  head << "\nCOUNT";
  for (int k = 0; k < nfloat + (colors ? 1 : 0); ++k) head << " 1";
  head << "\nWIDTH " << width << "\nHEIGHT " << height << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA "
       << (format == PcdFormat::kAscii ? "ascii" : format == PcdFormat::kBinary ? "binary" : "binary_compressed")
       << "\n";
  std::string out = head.str();

  auto value = [&](std::size_t i, int k) -> float { return k < 3 ? cloud.points[i][k] : cloud.normals[i][k - 3]; };
  auto packed = [&](std::size_t i) {
    const Rgb8& c = cloud.colors[i];
    return (255u << 24) | (static_cast<std::uint32_t>(c[0]) << 16) | (static_cast<std::uint32_t>(c[1]) << 8) | c[2];
  };
  auto put_u32 = [](std::string& s, std::uint32_t v) {
    if (!io_detail::HostIsLittleEndian()) v = __builtin_bswap32(v);
    s.append(reinterpret_cast<const char*>(&v), 4);
  };
  auto put_f32 = [&](std::string& s, float f) {
    std::uint32_t v;
    std::memcpy(&v, &f, 4);
    put_u32(s, v);
  };
  if (format == PcdFormat::kAscii) {
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < nfloat; ++k) {
        out += io_detail::FormatFloat(value(i, k));
        out += ' ';
      }
      if (colors) out += std::to_string(packed(i)) + ' ';
      out.back() = '\n';
    }
  } else {
    std::string data;
    data.reserve(n * point_size);
    if (format == PcdFormat::kBinary) {
      for (std::size_t i = 0; i < n; ++i) {
        for (int k = 0; k < nfloat; ++k) put_f32(data, value(i, k));
        if (colors) put_u32(data, packed(i));
      }
      out += data;
    } else {
      for (int k = 0; k < nfloat; ++k)
        for (std::size_t i = 0; i < n; ++i) put_f32(data, value(i, k));
      if (colors)
        for (std::size_t i = 0; i < n; ++i) put_u32(data, packed(i));
      // LZF's worst case grows the input by one byte per 32 (plus a little).
      std::string compressed(data.size() + data.size() / 16 + 64, '\0');
      unsigned size = 0;
      if (!data.empty()) {
        size = lzf_compress(data.data(), static_cast<unsigned>(data.size()), compressed.data(),
                            static_cast<unsigned>(compressed.size()));
        Require(size > 0, path, ": LZF compression failed");
      }
      put_u32(out, size);
      put_u32(out, static_cast<std::uint32_t>(data.size()));
      out.append(compressed.data(), size);
    }
  }
  io_detail::WriteFileBytes(path, out);
}

}  // namespace pickpose
