// pickpose/render/renderer.h: rasterises meshes into colour, metric depth and instance masks.
//
// A small interface with one real implementation (OpenGL 4.5 core through EGL: the surfaceless
// platform on Mesa/llvmpipe headless, the device platform on NVIDIA) behind a factory, so the
// OpenGL headers appear only in the .cpp. Conventions: OpenCV intrinsics (pixel centres at
// integers, y down) are converted to OpenGL once, inside the implementation. Depth is z along the
// optical axis in metres, rendered linear into a float target (no multisampling on depth/masks);
// 0 where nothing is drawn.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct Light {
  Vec3d direction_in_camera = Vec3d(0.2, -0.5, 1.0);  // direction the light travels (unit)
  double ambient = 0.35;   // 0..1
  double diffuse = 0.65;   // 0..1
  double specular = 0.1;   // 0..1
};

// A mesh placed in the scene. Meshes are uploaded once (AddMesh) and drawn many times.
struct RenderInstance {
  int mesh = -1;                            // handle from Renderer::AddMesh
  Pose world_from_object = Pose::Identity();
  int instance_id = 0;                      // written to the instance mask (1..65535); 0 draws colour and
                                            // depth but leaves the mask at background
  Vec3f tint = Vec3f::Ones();               // multiplies colour
};

struct RenderOutput {
  ImageU8 color;         // RGB, 3 channels
  ImageF depth;          // metres, z along the optical axis, 0 = background
  ImageU16 instance;     // instance_id of the visible surface per pixel, 0 = background
};

// Not thread-safe: one thread at a time per renderer (the EGL context is made current for each
// call and released afterwards, so consecutive calls may come from different threads).
class Renderer {
 public:
  virtual ~Renderer() = default;
  // Uploads a mesh (vertices in metres; vertex colours and/or texture+uvs; normals optional:
  // computed from faces when absent). Returns a handle.
  virtual int AddMesh(const Mesh& mesh) = 0;
  // Renders the instances seen from camera_from_world with the given intrinsics.
  virtual RenderOutput Render(const std::vector<RenderInstance>& instances, const Pose& camera_from_world,
                              const Intrinsics& intrinsics, const Light& light = {}) = 0;
  // Renders one instance alone (for the full-object mask of BOP's mask/ folder): depth and mask only.
  virtual RenderOutput RenderAlone(const RenderInstance& instance, const Pose& camera_from_world,
                                   const Intrinsics& intrinsics) = 0;
  // "EGL surfaceless (Mesa llvmpipe)", "EGL device (NVIDIA ...)", ...
  virtual std::string Description() const = 0;
};

struct RendererOptions {
  std::string platform = "auto";  // "auto", "device" (EGL_EXT_platform_device) or "surfaceless"
  double z_near = 0.05;           // metres
  double z_far = 10.0;            // metres
  // Skip triangles seen from behind (faces counter-clockwise seen from outside, as in Mesh).
  // Faster on llvmpipe (fewer triangles set up) but open meshes (a bin, a quad) vanish from
  // behind, so off by default.
  bool cull_back_faces = false;
  template <class V> void Visit(V& v) {
    v("platform", platform, "-", "EGL platform: auto, device or surfaceless");
    v("z_near", z_near, "m", "near clipping distance");
    v("z_far", z_far, "m", "far clipping distance");
    v("cull_back_faces", cull_back_faces, "-", "skip back-facing triangles (closed, outward-wound meshes only)");
  }
  std::string Check() const;
};

// Creates the OpenGL/EGL renderer; throws Error saying why when no EGL display/context can be had.
std::unique_ptr<Renderer> CreateRenderer(const RendererOptions& options = {});

}  // namespace pickpose
