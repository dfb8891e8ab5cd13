// PLY reader and writer (Turk 1994 / Bourke's "PLY - Polygon File Format"), written by hand.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/io/file_util.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/mesh_util.h"

namespace pickpose {
namespace {

using io_detail::ParseDouble;
using io_detail::ParseInt64;

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };
enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };

bool ParseType(std::string_view s, PlyType* t) {
  if (s == "char" || s == "int8") *t = PlyType::kInt8;
  else if (s == "uchar" || s == "uint8") *t = PlyType::kUint8;
  else if (s == "short" || s == "int16") *t = PlyType::kInt16;
  else if (s == "ushort" || s == "uint16") *t = PlyType::kUint16;
  else if (s == "int" || s == "int32") *t = PlyType::kInt32;
  else if (s == "uint" || s == "uint32") *t = PlyType::kUint32;
  else if (s == "float" || s == "float32") *t = PlyType::kFloat32;
  else if (s == "double" || s == "float64") *t = PlyType::kFloat64;
  else return false;
  return true;
}

int TypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool IsFloatType(PlyType t) { return t == PlyType::kFloat32 || t == PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // item type for lists
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  std::int64_t count = 0;
  std::vector<PlyProperty> properties;
  int Find(std::initializer_list<const char*> names) const {
    for (const char* n : names)
      for (std::size_t i = 0; i < properties.size(); ++i)
        if (!properties[i].is_list && properties[i].name == n) return static_cast<int>(i);
    return -1;
  }
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::string texture_file;
  std::size_t data_offset = 0;
};

const char* FormatName(PlyFormat f) {
  switch (f) {
    case PlyFormat::kAscii: return "ascii";
    case PlyFormat::kBinaryLittle: return "binary_little_endian";
    case PlyFormat::kBinaryBig: return "binary_big_endian";
  }
  return "?";
}

// Parses the header and checks every element count against the bytes that follow it, so a
// lying header fails here, before any allocation.
PlyHeader ParseHeader(const std::string& bytes, const std::string& path) {
  PlyHeader h;
  std::size_t pos = 0;
  int line_no = 0;
  bool saw_format = false, saw_end = false;
  while (pos < bytes.size()) {
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) eol = bytes.size();
    std::string_view line(bytes.data() + pos, eol - pos);
    pos = std::min(eol + 1, bytes.size());
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line_no == 1) {
      Require(line == "ply", path, ": not a PLY file (first line is not 'ply')");
      continue;
    }
    const auto tok = io_detail::SplitWhitespace(line);
    if (tok.empty()) continue;
    if (tok[0] == "end_header") {
      saw_end = true;
      break;
    }
    if (tok[0] == "comment" || tok[0] == "obj_info") {
      if (tok.size() >= 3 && tok[0] == "comment" && tok[1] == "TextureFile") {
        // The name may contain spaces: take the rest of the line after the keyword.
        const std::size_t at = line.find("TextureFile") + std::strlen("TextureFile");
        std::string name(line.substr(at));
        name.erase(0, name.find_first_not_of(" \t"));
        name.erase(name.find_last_not_of(" \t") + 1);
        h.texture_file = name;
      }
      continue;
    }
    if (tok[0] == "format") {
      Require(tok.size() == 3, path, ": header line ", line_no, ": malformed format line");
      if (tok[1] == "ascii") h.format = PlyFormat::kAscii;
      else if (tok[1] == "binary_little_endian") h.format = PlyFormat::kBinaryLittle;
      else if (tok[1] == "binary_big_endian") h.format = PlyFormat::kBinaryBig;
      else Fail(path, ": unknown PLY format '", std::string(tok[1]), "'");
      Require(tok[2] == "1.0", path, ": unsupported PLY version '", std::string(tok[2]), "'");
      saw_format = true;
      continue;
    }
    if (tok[0] == "element") {
      Require(tok.size() == 3, path, ": header line ", line_no, ": malformed element line");
      PlyElement e;
      e.name = std::string(tok[1]);
      if (!ParseInt64(tok[2], &e.count) || e.count < 0) {
        Fail(path, ": element ", e.name, " has count '", std::string(tok[2]),
             "', not a non-negative integer that fits 64 bits");
      }
      h.elements.push_back(std::move(e));
      continue;
    }
    if (tok[0] == "property") {
      Require(!h.elements.empty(), path, ": header line ", line_no, ": property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.is_list = true;
        Require(ParseType(tok[2], &p.count_type) && ParseType(tok[3], &p.type), path,
                ": header line ", line_no, ": unknown list property type");
        Require(!IsFloatType(p.count_type), path, ": header line ", line_no,
                ": list count type must be an integer type");
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        Require(ParseType(tok[1], &p.type), path, ": header line ", line_no,
                ": unknown property type '", std::string(tok[1]), "'");
        p.name = std::string(tok[2]);
      } else {
        Fail(path, ": header line ", line_no, ": malformed property line");
      }
      h.elements.back().properties.push_back(std::move(p));
      continue;
    }
    Fail(path, ": header line ", line_no, ": unknown keyword '", std::string(tok[0]), "'");
  }
  Require(line_no >= 1, path, ": empty file");
  Require(saw_end, path, ": header has no end_header line (truncated or not a PLY file)");
  Require(saw_format, path, ": header has no format line");
  h.data_offset = pos;

  // Size check: each element needs at least this many bytes (binary: the fixed-size properties
  // plus each list's count; ascii: one character and one separator per value).
  const auto available = static_cast<std::uint64_t>(bytes.size() - h.data_offset);
  std::uint64_t needed = 0;
  for (const PlyElement& e : h.elements) {
    std::uint64_t per = 0;
    for (const PlyProperty& p : e.properties)
      per += h.format == PlyFormat::kAscii ? 2 : TypeSize(p.is_list ? p.count_type : p.type);
    if (per == 0) continue;
    const auto count = static_cast<std::uint64_t>(e.count);
    if (count > (available + 1) / per || needed + count * per > available + 1) {
      Fail(path, ": header claims ", e.count, " ", e.name, " elements (at least ",
           static_cast<long double>(count) * per, " bytes) but the file has only ", available,
           " bytes of data after the header (size check before allocation)");
    }
    needed += count * per;
  }
  for (const PlyElement& e : h.elements) {
    if (e.name == "vertex" || e.name == "face") {
      Require(e.count <= std::numeric_limits<int>::max(), path, ": ", e.count, " ", e.name,
              " elements exceed the supported 2^31 - 1");
    }
  }
  return h;
}

// Reads values one at a time from binary or ascii element data.
class DataReader {
 public:
  DataReader(const std::string& bytes, const PlyHeader& h, const std::string& path)
      : p_(bytes.data() + h.data_offset), end_(bytes.data() + bytes.size()), format_(h.format),
        path_(path), swap_((h.format == PlyFormat::kBinaryLittle) != io_detail::HostIsLittleEndian()) {}

  // Ascii: moves to the next non-empty line; values are then taken from it.
  void BeginElement(const PlyElement& e, std::int64_t index) {
    element_ = &e;
    index_ = index;
    if (format_ != PlyFormat::kAscii) return;
    while (true) {
      if (p_ >= end_) Fail(path_, ": file ends before ", e.name, " ", index, " (truncated; header declares ", e.count, ")");
      const char* eol = static_cast<const char*>(std::memchr(p_, '\n', end_ - p_));
      if (!eol) eol = end_;
      tokens_ = io_detail::SplitWhitespace(std::string_view(p_, eol - p_));
      p_ = eol < end_ ? eol + 1 : end_;
      ++line_;
      if (!tokens_.empty()) break;
    }
    next_token_ = 0;
  }
  void EndElement() {
    if (format_ == PlyFormat::kAscii && next_token_ != tokens_.size()) {
      Fail(path_, ": ", element_->name, " ", index_, " (data line ", line_, ") has ", tokens_.size(),
           " values but the header's properties need ", next_token_);
    }
  }

  double Read(PlyType t) {
    if (format_ == PlyFormat::kAscii) {
      if (next_token_ >= tokens_.size()) {
        Fail(path_, ": ", element_->name, " ", index_, " (data line ", line_, ") has only ",
             tokens_.size(), " values, fewer than the header's properties need");
      }
      double v = 0;
      const std::string_view tok = tokens_[next_token_++];
      if (!ParseDouble(tok, &v)) {
        Fail(path_, ": ", element_->name, " ", index_, " (data line ", line_, "): '", std::string(tok),
             "' is not a number");
      }
      return v;
    }
    const int n = TypeSize(t);
    if (end_ - p_ < n) {
      Fail(path_, ": file ends inside ", element_->name, " ", index_, " of ", element_->count, " (truncated)");
    }
    unsigned char b[8];
    std::memcpy(b, p_, n);
    p_ += n;
    if (swap_) std::reverse(b, b + n);
    switch (t) {
      case PlyType::kInt8: { std::int8_t v; std::memcpy(&v, b, 1); return v; }
      case PlyType::kUint8: return b[0];
      case PlyType::kInt16: { std::int16_t v; std::memcpy(&v, b, 2); return v; }
      case PlyType::kUint16: { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      case PlyType::kInt32: { std::int32_t v; std::memcpy(&v, b, 4); return v; }
      case PlyType::kUint32: { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      case PlyType::kFloat32: { float v; std::memcpy(&v, b, 4); return v; }
      case PlyType::kFloat64: { double v; std::memcpy(&v, b, 8); return v; }
    }
    return 0;
  }

  // A list's length, checked to be a non-negative integer that the remaining data can hold.
  std::int64_t ReadCount(const PlyProperty& p) {
    const double c = Read(p.count_type);
    if (!(c >= 0) || c != std::floor(c) || c > 1e9) {
      Fail(path_, ": ", element_->name, " ", index_, ": list ", p.name, " has invalid length ", c);
    }
    const auto count = static_cast<std::int64_t>(c);
    const std::int64_t min_bytes = format_ == PlyFormat::kAscii ? 0 : count * TypeSize(p.type);
    if (min_bytes > end_ - p_) {
      Fail(path_, ": ", element_->name, " ", index_, ": list ", p.name, " of length ", count,
           " runs past the end of the file (truncated)");
    }
    return count;
  }

  void Skip(const PlyProperty& p) {
    if (!p.is_list) {
      Read(p.type);
      return;
    }
    const std::int64_t n = ReadCount(p);
    if (format_ == PlyFormat::kAscii) {
      for (std::int64_t i = 0; i < n; ++i) Read(p.type);
    } else {
      p_ += n * TypeSize(p.type);  // ReadCount checked the bytes exist.
    }
  }

 private:
  const char* p_;
  const char* end_;
  PlyFormat format_;
  const std::string& path_;
  bool swap_;
  const PlyElement* element_ = nullptr;
  std::int64_t index_ = 0;
  std::vector<std::string_view> tokens_;
  std::size_t next_token_ = 0;
  std::int64_t line_ = 0;
};

std::uint8_t ColorValue(double v, PlyType t) {
  double c = v;
  if (IsFloatType(t)) c = v * 255.0;
  else if (t == PlyType::kUint16) c = v / 257.0;
  if (!std::isfinite(c)) c = 0;
  return static_cast<std::uint8_t>(std::clamp(std::lround(c), 0L, 255L));
}

}  // namespace

Mesh ReadPly(const std::string& path, double scale) {
  io_detail::RequireScale(scale, path);
  const std::string bytes = io_detail::ReadFileBytes(path);
  const PlyHeader h = ParseHeader(bytes, path);
  const PlyElement* vertex_el = nullptr;
  for (const auto& e : h.elements)
    if (e.name == "vertex") vertex_el = &e;
  Require(vertex_el != nullptr, path, ": no vertex element");
  const int ix = vertex_el->Find({"x"}), iy = vertex_el->Find({"y"}), iz = vertex_el->Find({"z"});
  Require(ix >= 0 && iy >= 0 && iz >= 0, path, ": vertex element lacks x, y or z");
  const int inx = vertex_el->Find({"nx", "normal_x"}), iny = vertex_el->Find({"ny", "normal_y"}),
            inz = vertex_el->Find({"nz", "normal_z"});
  const int ir = vertex_el->Find({"red", "diffuse_red", "r"}), ig = vertex_el->Find({"green", "diffuse_green", "g"}),
            ib = vertex_el->Find({"blue", "diffuse_blue", "b"});
  const int iu = vertex_el->Find({"u", "s", "texture_u", "texture_s"}),
            iv = vertex_el->Find({"v", "t", "texture_v", "texture_t"});
  const bool has_normals = inx >= 0 && iny >= 0 && inz >= 0;
  const bool has_colors = ir >= 0 && ig >= 0 && ib >= 0;
  const bool has_uv = iu >= 0 && iv >= 0;

  Mesh mesh;
  DataReader reader(bytes, h, path);
  std::vector<double> values;
  for (const PlyElement& e : h.elements) {
    const bool is_vertex = &e == vertex_el;
    const bool is_face = e.name == "face";
    int face_list = -1;
    if (is_face) {
      for (std::size_t i = 0; i < e.properties.size(); ++i)
        if (e.properties[i].is_list && (e.properties[i].name == "vertex_indices" || e.properties[i].name == "vertex_index"))
          face_list = static_cast<int>(i);
      Require(face_list >= 0 || e.count == 0, path, ": face element has no vertex_indices list");
      mesh.faces.reserve(static_cast<std::size_t>(e.count));
    }
    if (is_vertex) {
      const auto n = static_cast<std::size_t>(e.count);
      mesh.vertices.resize(n);
      if (has_normals) mesh.normals.resize(n);
      if (has_colors) mesh.colors.resize(n);
      if (has_uv) mesh.uvs.resize(n);
      values.assign(e.properties.size(), 0.0);
    }
    std::vector<int> polygon;
    for (std::int64_t i = 0; i < e.count; ++i) {
      reader.BeginElement(e, i);
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        if (is_vertex && !p.is_list) {
          values[k] = reader.Read(p.type);
        } else if (is_face && static_cast<int>(k) == face_list) {
          const std::int64_t n = reader.ReadCount(p);
          polygon.clear();
          for (std::int64_t j = 0; j < n; ++j) {
            const double idx = reader.Read(p.type);
            if (!(idx >= 0) || idx != std::floor(idx) || idx > std::numeric_limits<int>::max()) {
              Fail(path, ": face ", i, " has invalid vertex index ", idx);
            }
            polygon.push_back(static_cast<int>(idx));
          }
          Require(n >= 3, path, ": face ", i, " has ", n, " vertices; at least 3 needed");
          for (std::int64_t j = 1; j + 1 < n; ++j)  // fan triangulation
            mesh.faces.emplace_back(polygon[0], polygon[j], polygon[j + 1]);
        } else {
          reader.Skip(p);
        }
      }
      reader.EndElement();
      if (is_vertex) {
        const auto vi = static_cast<std::size_t>(i);
        mesh.vertices[vi] = Vec3f(static_cast<float>(values[ix] * scale), static_cast<float>(values[iy] * scale),
                                  static_cast<float>(values[iz] * scale));
        if (has_normals) mesh.normals[vi] = Vec3f(values[inx], values[iny], values[inz]);
        if (has_colors) {
          mesh.colors[vi] = Rgb8(ColorValue(values[ir], e.properties[ir].type), ColorValue(values[ig], e.properties[ig].type),
                                 ColorValue(values[ib], e.properties[ib].type));
        }
        // File v points up (OBJ / MeshLab convention); Mesh v points down (types.h).
        if (has_uv) mesh.uvs[vi] = Vec2f(static_cast<float>(values[iu]), static_cast<float>(1.0 - values[iv]));
      }
    }
  }
  io_detail::FinishMesh(mesh, path);
  if (!h.texture_file.empty()) {
    const std::string tex = io_detail::JoinPath(io_detail::DirName(path), h.texture_file);
    Require(io_detail::IsFile(tex), path, ": texture file '", h.texture_file, "' (", tex, ") does not exist");
    mesh.texture = ReadTextureU8(tex);
  }
  return mesh;
}

FileSummary SummarizePly(const std::string& path) {
  const std::string bytes = io_detail::ReadFileBytes(path);
  const PlyHeader h = ParseHeader(bytes, path);
  FileSummary s;
  s.format = std::string("ply ") + FormatName(h.format);
  for (const auto& e : h.elements) {
    if (e.name == "vertex") {
      s.num_points = e.count;
      for (const auto& p : e.properties) s.fields.push_back(p.name);
    } else if (e.name == "face") {
      s.num_faces = e.count;
    }
  }
  if (!h.texture_file.empty()) s.fields.push_back("texture:" + h.texture_file);
  return s;
}

void WritePly(const std::string& path, const Mesh& mesh, bool binary, double scale) {
  io_detail::RequireScale(scale, path);
  const std::size_t n = mesh.vertices.size();
  const bool normals = mesh.HasNormals(), colors = mesh.HasColors();
  const bool uvs = mesh.uvs.size() == n && n > 0;
  for (std::size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      Require(mesh.faces[f][k] >= 0 && static_cast<std::size_t>(mesh.faces[f][k]) < n, path, ": face ", f,
              " uses vertex ", mesh.faces[f][k], " but the mesh has ", n, " vertices");
  std::string texture_name;
  if (mesh.HasTexture()) {
    std::string stem = path.substr(path.find_last_of('/') + 1);
    stem = stem.substr(0, stem.find_last_of('.'));
    texture_name = stem + ".png";
  }
  std::ostringstream head;
  head << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\ncomment pickpose\n";
  if (!texture_name.empty()) head << "comment TextureFile " << texture_name << "\n";
  head << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) head << "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) head << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (uvs) head << "property float texture_u\nproperty float texture_v\n";
  head << "element face " << mesh.faces.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::string out = head.str();
  const double factor = scale;  // file = mesh * scale (1000 writes millimetres from metres)
  const bool swap = !io_detail::HostIsLittleEndian();
  auto put_bytes = [&](const void* src, int size) {
    char b[4];
    std::memcpy(b, src, size);
    if (swap) std::reverse(b, b + size);
    out.append(b, size);
  };
  auto put_float = [&](float v) {
    if (binary) {
      put_bytes(&v, 4);
    } else {
      out += io_detail::FormatFloat(v);
      out += ' ';
    }
  };
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) put_float(static_cast<float>(mesh.vertices[i][c] * factor));
    if (normals) for (int k = 0; k < 3; ++k) put_float(mesh.normals[i][k]);
    if (colors) {
      for (int k = 0; k < 3; ++k) {
        if (binary) out.push_back(static_cast<char>(mesh.colors[i][k]));
        else out += std::to_string(mesh.colors[i][k]) + ' ';
      }
    }
    if (uvs) {
      put_float(mesh.uvs[i].x());
      put_float(1.0f - mesh.uvs[i].y());  // Mesh v down -> file v up
    }
    if (!binary) out.back() = '\n';
  }
  for (const Vec3i& f : mesh.faces) {
    if (binary) {
      out.push_back(3);
      for (int k = 0; k < 3; ++k) {
        const std::int32_t idx = f[k];
        put_bytes(&idx, 4);
      }
    } else {
      out += "3 " + std::to_string(f[0]) + ' ' + std::to_string(f[1]) + ' ' + std::to_string(f[2]) + '\n';
    }
  }
  io_detail::WriteFileBytes(path, out);
  if (!texture_name.empty()) WritePng(io_detail::JoinPath(io_detail::DirName(path), texture_name), mesh.texture);
}

}  // namespace pickpose
