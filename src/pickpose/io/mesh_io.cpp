// OBJ through tinyobjloader, and the by-extension dispatchers of pickpose/io/mesh_io.h.
#include "pickpose/io/mesh_io.h"

#include <tiny_obj_loader.h>

#include <map>
#include <tuple>

#include "pickpose/core/error.h"
#include "pickpose/io/file_util.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_util.h"

namespace pickpose {

Mesh ReadObj(const std::string& path, double scale) {
  io_detail::RequireScale(scale, path);
  Require(io_detail::IsFile(path), path, ": cannot open (no such file)");
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  config.mtl_search_path = io_detail::DirName(path);
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path, config)) Fail(path, ": cannot parse OBJ: ", reader.Error());
  const tinyobj::attrib_t& attrib = reader.GetAttrib();

  // OBJ indexes positions, normals and uvs separately: one Mesh vertex per distinct triple.
  Mesh mesh;
  std::map<std::tuple<int, int, int>, int> vertex_of;
  bool any_normal = false, any_uv = false, all_normal = true, all_uv = true;
  for (const auto& shape : reader.GetShapes()) {
    const auto& idx = shape.mesh.indices;
    Require(idx.size() % 3 == 0, path, ": shape ", shape.name, " is not triangulated");
    for (std::size_t c = 0; c < idx.size(); c += 3) {
      Vec3i face;
      for (int k = 0; k < 3; ++k) {
        const tinyobj::index_t& t = idx[c + k];
        Require(t.vertex_index >= 0 && 3 * static_cast<std::size_t>(t.vertex_index) + 2 < attrib.vertices.size(),
                path, ": face uses vertex ", t.vertex_index, " out of range");
        const auto key = std::make_tuple(t.vertex_index, t.normal_index, t.texcoord_index);
        auto it = vertex_of.find(key);
        if (it == vertex_of.end()) {
          const int id = static_cast<int>(mesh.vertices.size());
          it = vertex_of.emplace(key, id).first;
          const float* v = &attrib.vertices[3 * t.vertex_index];
          mesh.vertices.emplace_back(v[0] * scale, v[1] * scale, v[2] * scale);
          Vec3f n = Vec3f::Zero();
          if (t.normal_index >= 0 && 3 * static_cast<std::size_t>(t.normal_index) + 2 < attrib.normals.size()) {
            const float* p = &attrib.normals[3 * t.normal_index];
            n = Vec3f(p[0], p[1], p[2]);
            any_normal = true;
          } else {
            all_normal = false;
          }
          mesh.normals.push_back(n);
          Vec2f uv = Vec2f::Zero();
          if (t.texcoord_index >= 0 && 2 * static_cast<std::size_t>(t.texcoord_index) + 1 < attrib.texcoords.size()) {
            const float* p = &attrib.texcoords[2 * t.texcoord_index];
            uv = Vec2f(p[0], 1.0f - p[1]);  // OBJ v points up; Mesh v points down
            any_uv = true;
          } else {
            all_uv = false;
          }
          mesh.uvs.push_back(uv);
        }
        face[k] = it->second;
      }
      mesh.faces.push_back(face);
    }
  }
  if (!any_normal) mesh.normals.clear();
  if (!any_uv || !all_uv) mesh.uvs.clear();
  (void)all_normal;  // vertices without a normal get one from their faces in FinishMesh
  io_detail::FinishMesh(mesh, path);
  for (const auto& m : reader.GetMaterials()) {
    if (m.diffuse_texname.empty()) continue;
    const std::string tex = io_detail::JoinPath(io_detail::DirName(path), m.diffuse_texname);
    Require(io_detail::IsFile(tex), path, ": texture '", m.diffuse_texname, "' (", tex, ") does not exist");
    mesh.texture = ReadTextureU8(tex);
    break;
  }
  return mesh;
}

Mesh ReadMesh(const std::string& path, double scale) {
  const std::string ext = io_detail::Extension(path);
  if (ext == "ply") return ReadPly(path, scale);
  if (ext == "obj") return ReadObj(path, scale);
  if (ext == "pcd") {
    const PointCloud cloud = ReadPcd(path, scale);
    Mesh mesh;
    mesh.vertices = cloud.points;
    mesh.normals = cloud.normals;
    mesh.colors = cloud.colors;
    return mesh;
  }
  Fail(path, ": unknown mesh file extension '.", ext, "' (.ply, .obj or .pcd expected)");
}

PointCloud VerticesAsCloud(const Mesh& mesh) {
  PointCloud cloud;
  cloud.points = mesh.vertices;
  if (mesh.HasNormals()) cloud.normals = mesh.normals;
  if (mesh.HasColors()) cloud.colors = mesh.colors;
  cloud.width = static_cast<int>(cloud.points.size());
  cloud.height = 1;
  return cloud;
}

PointCloud ReadCloud(const std::string& path, double scale) {
  if (io_detail::Extension(path) == "pcd") return ReadPcd(path, scale);
  return VerticesAsCloud(ReadMesh(path, scale));
}

}  // namespace pickpose
