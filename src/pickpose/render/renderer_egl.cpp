// pickpose/render/renderer_egl.cpp: the OpenGL 4.5 core renderer on a surfaceless EGL context.
//
// Pipeline: one program draws every instance into a framebuffer object with four attachments
//   0: RGBA8  shaded colour (Lambert + ambient + Blinn-Phong specular, vertex colour or texture
//             times tint),
//   1: R32F   linear depth: camera-frame z in metres written by the fragment shader (not the
//             non-linear depth buffer), 0 where nothing is drawn,
//   2: R16UI  instance id, 0 = background,
//   depth: DEPTH_COMPONENT32F, only for the z-test.
// No multisampling anywhere, so depth and ids are never blended across edges.
//
// Conventions (CONVENTIONS.md): meshes and poses in metres; the camera is OpenCV's (x right,
// y down, z forward, pixel centres at integer coordinates). The conversion to OpenGL happens once,
// in ProjectionFromIntrinsics below, and glReadPixels rows are flipped back into image rows.
#include <epoxy/egl.h>
#include <epoxy/gl.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/render/renderer.h"

namespace pickpose {

std::string RendererOptions::Check() const {
  if (platform != "auto" && platform != "device" && platform != "surfaceless") {
    return "platform must be auto, device or surfaceless, got '" + platform + "'";
  }
  if (!(std::isfinite(z_near) && z_near > 0)) return "z_near must be a positive finite distance (metres)";
  if (!(std::isfinite(z_far) && z_far > z_near)) return "z_far must be finite and greater than z_near";
  return {};
}

namespace {

std::string Hex(unsigned value) {
  std::ostringstream out;
  out << "0x" << std::hex << value;
  return out.str();
}

// Throws Error naming the EGL step when the last EGL call failed.
void CheckEgl(bool ok, const char* step) {
  if (!ok) Fail("renderer: EGL step ", step, " failed (eglGetError ", Hex(static_cast<unsigned>(eglGetError())), ")");
}

// Throws Error naming the GL step when glGetError reports an error (all queued errors drained).
void CheckGl(const char* step) {
  GLenum first = glGetError();
  if (first == GL_NO_ERROR) return;
  for (int i = 0; i < 16 && glGetError() != GL_NO_ERROR; ++i) {
  }
  Fail("renderer: OpenGL step ", step, " failed (glGetError ", Hex(first), ")");
}

// True when the space-separated extension list contains `name` as a whole token.
bool HasExtension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    const bool starts = p == list || p[-1] == ' ';
    const bool ends = p[n] == '\0' || p[n] == ' ';
    if (starts && ends) return true;
  }
  return false;
}

// eglTerminate destroys every context of a display, and eglGetPlatformDisplay returns the same
// display for the same arguments, so displays are reference-counted across renderers.
std::mutex& DisplayMutex() {
  static std::mutex mutex;
  return mutex;
}
std::map<EGLDisplay, int>& DisplayRefs() {
  static std::map<EGLDisplay, int> refs;
  return refs;
}
void AcquireDisplay(EGLDisplay display) {
  std::lock_guard<std::mutex> lock(DisplayMutex());
  ++DisplayRefs()[display];
}
void ReleaseDisplay(EGLDisplay display) {
  std::lock_guard<std::mutex> lock(DisplayMutex());
  auto it = DisplayRefs().find(display);
  if (it == DisplayRefs().end()) return;
  if (--it->second == 0) {
    DisplayRefs().erase(it);
    eglTerminate(display);
  }
}

// A configuration for desktop OpenGL without window surfaces (pbuffer-capable first, then any),
// or nullptr. eglChooseConfig's default EGL_SURFACE_TYPE is EGL_WINDOW_BIT, which headless
// displays do not offer, so the surface type is always given.
EGLConfig ChooseConfig(EGLDisplay display) {
  for (EGLint surface_type : {EGLint(EGL_PBUFFER_BIT), EGLint(0)}) {
    const EGLint attributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, surface_type, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (eglChooseConfig(display, attributes, &config, 1, &count) == EGL_TRUE && count > 0) return config;
  }
  return nullptr;
}

// True when the display can give a surfaceless desktop-OpenGL context.
bool Usable(EGLDisplay display) {
  return HasExtension(eglQueryString(display, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context") &&
         ChooseConfig(display) != nullptr;
}

// An initialised display and what it is.
struct Display {
  EGLDisplay display = EGL_NO_DISPLAY;
  std::string description;
};

bool Initialize(EGLDisplay display) {
  if (display == EGL_NO_DISPLAY) return false;
  EGLint major = 0, minor = 0;
  if (eglInitialize(display, &major, &minor) != EGL_TRUE) return false;
  AcquireDisplay(display);
  return true;
}

// EGL_EXT_platform_device: the first device whose display initialises and offers desktop GL
// (NVIDIA headless; Mesa also lists a software device). Appends to `why` when none works.
Display OpenDeviceDisplay(const char* client_extensions, std::string& why) {
  if (!HasExtension(client_extensions, "EGL_EXT_platform_device") ||
      !HasExtension(client_extensions, "EGL_EXT_device_enumeration")) {
    why += " EGL_EXT_platform_device/EGL_EXT_device_enumeration not offered;";
    return {};
  }
  EGLDeviceEXT devices[16];
  EGLint count = 0;
  if (eglQueryDevicesEXT(16, devices, &count) != EGL_TRUE || count <= 0) {
    why += " eglQueryDevicesEXT found no device;";
    return {};
  }
  for (EGLint i = 0; i < count; ++i) {
    EGLDisplay display = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
    if (!Initialize(display)) continue;
    if (!Usable(display)) {  // e.g. a device without desktop OpenGL configurations
      ReleaseDisplay(display);
      continue;
    }
    const char* vendor = eglQueryString(display, EGL_VENDOR);
    std::string name = "EGL device " + std::to_string(i) + " (" + (vendor ? vendor : "unknown vendor") + ")";
    return {display, name};
  }
  why += " no EGL device offered a surfaceless desktop-OpenGL display;";
  return {};
}

// EGL_MESA_platform_surfaceless: Mesa without any window system (llvmpipe on a CPU-only host).
Display OpenSurfacelessDisplay(const char* client_extensions, std::string& why) {
  if (!HasExtension(client_extensions, "EGL_MESA_platform_surfaceless")) {
    why += " EGL_MESA_platform_surfaceless not offered;";
    return {};
  }
  EGLDisplay display = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (!Initialize(display)) {
    why += " surfaceless display did not initialise (eglGetError " + Hex(static_cast<unsigned>(eglGetError())) + ");";
    return {};
  }
  return {display, "EGL surfaceless (Mesa)"};
}

// Opens the display of one platform ("device" or "surfaceless"); appends to `why` on failure.
Display OpenDisplay(const std::string& platform, std::string& why) {
  const char* client_extensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  Require(client_extensions != nullptr, "renderer: EGL has no client extensions (EGL 1.5 / EGL_EXT_client_extensions needed)");
  Require(HasExtension(client_extensions, "EGL_EXT_platform_base"),
          "renderer: EGL_EXT_platform_base is not offered, cannot open a headless display");
  return platform == "device" ? OpenDeviceDisplay(client_extensions, why)
                              : OpenSurfacelessDisplay(client_extensions, why);
}

// Column-major 4x4 for glUniformMatrix4fv.
using Mat4f = Eigen::Matrix4f;

// OpenCV intrinsics -> OpenGL clip coordinates, for points already in the OpenCV camera frame
// (x right, y down, z forward; no axis flip of the view matrix is needed).
//
// OpenCV: a point projects to u = fx x/z + cx, v = fy y/z + cy with pixel centres at integers.
// OpenGL window coordinates put the centre of pixel column i at x_w = i + 0.5 and count rows
// from the bottom: framebuffer row r has its centre at y_w = r + 0.5. Rows are flipped on read
// back (image row v = H - 1 - r), so the centre of image row v is at y_w = H - v - 0.5. Hence
//   x_w = u + 0.5,   y_w = H - (v + 0.5).
// With w_clip = z and NDC = clip / w, x_w = W (x_ndc + 1) / 2 and y_w = H (y_ndc + 1) / 2:
//   x_ndc = (2 fx x/z + 2 cx + 1) / W - 1  =>  x_clip = (2 fx / W) x + ((2 cx + 1) / W - 1) z
//   y_ndc = 1 - (2 fy y/z + 2 cy + 1) / H  =>  y_clip = -(2 fy / H) y + (1 - (2 cy + 1) / H) z
// and z_ndc runs from -1 at z = near to +1 at z = far:
//   z_clip = (f + n) / (f - n) z - 2 f n / (f - n),   w_clip = z.
// The depth test therefore sees depth increasing with camera z (GL_LESS keeps the nearest).
Mat4f ProjectionFromIntrinsics(const Intrinsics& k, double n, double f) {
  const double w = k.width, h = k.height;
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = 2.0 * k.fx / w;
  p(0, 2) = (2.0 * k.cx + 1.0) / w - 1.0;
  p(1, 1) = -2.0 * k.fy / h;
  p(1, 2) = 1.0 - (2.0 * k.cy + 1.0) / h;
  p(2, 2) = (f + n) / (f - n);
  p(2, 3) = -2.0 * f * n / (f - n);
  p(3, 2) = 1.0;
  return p.cast<float>();
}

const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_color;
layout(location = 3) in vec2 a_uv;
uniform mat4 u_camera_from_object;  // OpenCV camera frame, metres
uniform mat4 u_projection;          // ProjectionFromIntrinsics
out vec3 v_position;                // camera frame
out vec3 v_normal;                  // camera frame
out vec3 v_color;
out vec2 v_uv;
void main() {
  vec4 p = u_camera_from_object * vec4(a_position, 1.0);
  v_position = p.xyz;
  v_normal = mat3(u_camera_from_object) * a_normal;  // rigid: the rotation maps normals
  v_color = a_color;
  v_uv = a_uv;
  gl_Position = u_projection * p;
}
)";

const char* kFragmentShader = R"(#version 330 core
in vec3 v_position;
in vec3 v_normal;
in vec3 v_color;
in vec2 v_uv;
uniform bool u_has_normals;
uniform bool u_has_texture;
uniform sampler2D u_texture;
uniform vec3 u_tint;
uniform uint u_instance_id;
uniform vec3 u_light_to;            // unit direction from the surface towards the light
uniform vec3 u_light;               // ambient, diffuse, specular
layout(location = 0) out vec4 o_color;
layout(location = 1) out float o_depth;
layout(location = 2) out uint o_instance;
void main() {
  // Flat face normals from screen-space derivatives when the mesh has none.
  vec3 n = u_has_normals ? normalize(v_normal) : normalize(cross(dFdx(v_position), dFdy(v_position)));
  vec3 to_eye = normalize(-v_position);
  if (dot(n, to_eye) < 0.0) n = -n;  // two-sided lighting (inconsistent windings still shade)
  vec3 albedo = (u_has_texture ? texture(u_texture, v_uv).rgb : v_color) * u_tint;
  float lambert = max(dot(n, u_light_to), 0.0);
  vec3 h = normalize(u_light_to + to_eye);  // Blinn-Phong half vector
  float specular = lambert > 0.0 ? pow(max(dot(n, h), 0.0), 32.0) : 0.0;
  vec3 c = albedo * (u_light.x + u_light.y * lambert) + vec3(u_light.z * specular);
  o_color = vec4(clamp(c, 0.0, 1.0), 1.0);
  o_depth = v_position.z;
  o_instance = u_instance_id;
}
)";

GLuint CompileShader(GLenum type, const char* source, const char* name) {
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[2048] = {0};
    glGetShaderInfoLog(shader, sizeof(log) - 1, nullptr, log);
    glDeleteShader(shader);
    Fail("renderer: compiling the ", name, " shader failed: ", log);
  }
  CheckGl("glCompileShader");
  return shader;
}

struct GpuMesh {
  GLuint vao = 0, vbo = 0, ebo = 0, texture = 0;
  GLsizei index_count = 0;
  GLenum index_type = GL_UNSIGNED_INT;
  bool has_normals = false;
  Bounds bounds;
};

// Interleaved vertex: position, normal, colour (0..1), uv.
struct Vertex {
  float position[3];
  float normal[3];
  float color[3];
  float uv[2];
};

class EglRenderer final : public Renderer {
 public:
  // "auto" tries the device platform, then surfaceless; a platform whose display opens but whose
  // context or shaders fail is given back and the next one tried.
  explicit EglRenderer(const RendererOptions& options) : options_(options) {
    RequireValid(options, "RendererOptions");
    const std::vector<std::string> platforms =
        options.platform == "auto" ? std::vector<std::string>{"device", "surfaceless"}
                                   : std::vector<std::string>{options.platform};
    std::string why;
    for (const std::string& platform : platforms) {
      const Display display = OpenDisplay(platform, why);
      if (display.display == EGL_NO_DISPLAY) continue;
      display_ = display.display;
      try {
        CreateContext();
        description_ = display.description;
        Current current(*this);
        const char* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
        const char* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
        description_ += std::string(", ") + (renderer ? renderer : "?") + ", OpenGL " + (version ? version : "?");
        CreateProgram();
        return;
      } catch (const Error& e) {
        why += std::string(" ") + platform + ": " + e.what() + ";";
        Destroy();
      }
    }
    Fail("renderer: no usable EGL display for platform '", options.platform, "':", why);
  }

  ~EglRenderer() override { Destroy(); }

  int AddMesh(const Mesh& mesh) override {
    const std::size_t nv = mesh.vertices.size();
    Require(nv > 0, "renderer: AddMesh: the mesh has no vertices");
    Require(!mesh.faces.empty(), "renderer: AddMesh: the mesh has no faces (a point cloud cannot be rendered)");
    Require(nv < (1u << 31), "renderer: AddMesh: too many vertices (", nv, ")");
    Require(mesh.normals.empty() || mesh.normals.size() == nv, "renderer: AddMesh: ", mesh.normals.size(),
            " normals for ", nv, " vertices");
    Require(mesh.colors.empty() || mesh.colors.size() == nv, "renderer: AddMesh: ", mesh.colors.size(),
            " colours for ", nv, " vertices");
    Require(mesh.uvs.empty() || mesh.uvs.size() == nv, "renderer: AddMesh: ", mesh.uvs.size(), " uvs for ", nv,
            " vertices");
    const bool textured = mesh.HasTexture();
    if (textured) {
      const ImageU8& t = mesh.texture;
      Require(t.channels == 1 || t.channels == 3 || t.channels == 4, "renderer: AddMesh: texture has ",
              t.channels, " channels (1, 3 or 4 expected)");
      Require(t.data.size() == static_cast<std::size_t>(t.width) * t.height * t.channels,
              "renderer: AddMesh: texture data size does not match its width, height and channels");
    }
    std::vector<Vertex> vertices(nv);
    GpuMesh gpu;
    gpu.has_normals = mesh.HasNormals();
    for (std::size_t i = 0; i < nv; ++i) {
      const Vec3f& p = mesh.vertices[i];
      Require(p.allFinite(), "renderer: AddMesh: vertex ", i, " is not finite");
      gpu.bounds.Extend(p);
      Vertex& v = vertices[i];
      for (int c = 0; c < 3; ++c) {
        v.position[c] = p[c];
        v.normal[c] = gpu.has_normals ? mesh.normals[i][c] : 0.0f;
        v.color[c] = mesh.HasColors() ? mesh.colors[i][c] / 255.0f : 1.0f;
      }
      if (gpu.has_normals && !mesh.normals[i].allFinite()) {
        Fail("renderer: AddMesh: normal ", i, " is not finite");
      }
      v.uv[0] = mesh.uvs.empty() ? 0.0f : mesh.uvs[i].x();
      v.uv[1] = mesh.uvs.empty() ? 0.0f : mesh.uvs[i].y();
    }
    std::vector<std::uint32_t> indices;
    indices.reserve(mesh.faces.size() * 3);
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      for (int c = 0; c < 3; ++c) {
        const int index = mesh.faces[f][c];
        Require(index >= 0 && static_cast<std::size_t>(index) < nv, "renderer: AddMesh: face ", f,
                " refers to vertex ", index, " but the mesh has ", nv, " vertices");
        indices.push_back(static_cast<std::uint32_t>(index));
      }
    }
    Require(indices.size() < (1u << 31), "renderer: AddMesh: too many faces");

    Current current(*this);
    try {
      Upload(vertices, indices, textured ? &mesh.texture : nullptr, gpu);
    } catch (...) {
      Release(gpu);  // nothing half-uploaded stays behind
      throw;
    }
    meshes_.push_back(gpu);
    return static_cast<int>(meshes_.size()) - 1;
  }

  RenderOutput Render(const std::vector<RenderInstance>& instances, const Pose& camera_from_world,
                      const Intrinsics& intrinsics, const Light& light) override {
    return Draw(instances, camera_from_world, intrinsics, light, /*with_color=*/true);
  }

  RenderOutput RenderAlone(const RenderInstance& instance, const Pose& camera_from_world,
                           const Intrinsics& intrinsics) override {
    return Draw({instance}, camera_from_world, intrinsics, Light{}, /*with_color=*/false);
  }

  std::string Description() const override { return description_; }

 private:
  // Vertex buffer, index buffer (16-bit when the vertices allow), VAO and optional texture.
  static void Upload(const std::vector<Vertex>& vertices, const std::vector<std::uint32_t>& indices,
                     const ImageU8* texture, GpuMesh& gpu) {
    const std::size_t nv = vertices.size();
    glGenVertexArrays(1, &gpu.vao);
    glBindVertexArray(gpu.vao);
    glGenBuffers(1, &gpu.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, gpu.vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(Vertex)), vertices.data(),
                 GL_STATIC_DRAW);
    glGenBuffers(1, &gpu.ebo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, gpu.ebo);
    if (nv <= 65536) {  // 16-bit indices: half the index traffic for the common small meshes
      std::vector<std::uint16_t> short_indices(indices.begin(), indices.end());
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(short_indices.size() * sizeof(std::uint16_t)),
                   short_indices.data(), GL_STATIC_DRAW);
      gpu.index_type = GL_UNSIGNED_SHORT;
    } else {
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(indices.size() * sizeof(std::uint32_t)),
                   indices.data(), GL_STATIC_DRAW);
    }
    CheckGl("glBufferData (mesh upload)");
    const auto attribute = [](GLuint location, GLint size, std::size_t offset) {
      glEnableVertexAttribArray(location);
      glVertexAttribPointer(location, size, GL_FLOAT, GL_FALSE, sizeof(Vertex), reinterpret_cast<const void*>(offset));
    };
    attribute(0, 3, offsetof(Vertex, position));
    attribute(1, 3, offsetof(Vertex, normal));
    attribute(2, 3, offsetof(Vertex, color));
    attribute(3, 2, offsetof(Vertex, uv));
    glBindVertexArray(0);
    CheckGl("glVertexAttribPointer");
    gpu.index_count = static_cast<GLsizei>(indices.size());
    if (texture != nullptr) {
      const ImageU8& t = *texture;
      glGenTextures(1, &gpu.texture);
      glBindTexture(GL_TEXTURE_2D, gpu.texture);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      // Image row 0 (top) goes to t = 0, so uv v (down, as in Mesh) samples texture t = v directly.
      const GLenum format = t.channels == 1 ? GL_RED : (t.channels == 3 ? GL_RGB : GL_RGBA);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, t.width, t.height, 0, format, GL_UNSIGNED_BYTE, t.data.data());
      CheckGl("glTexImage2D (mesh texture)");
      if (t.channels == 1) {
        const GLint swizzle[4] = {GL_RED, GL_RED, GL_RED, GL_ONE};
        glTexParameteriv(GL_TEXTURE_2D, GL_TEXTURE_SWIZZLE_RGBA, swizzle);
      }
      glGenerateMipmap(GL_TEXTURE_2D);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
      glBindTexture(GL_TEXTURE_2D, 0);
      CheckGl("glGenerateMipmap (mesh texture)");
    }
  }

  static void Release(GpuMesh& m) {
    if (m.vao != 0) glDeleteVertexArrays(1, &m.vao);
    if (m.vbo != 0) glDeleteBuffers(1, &m.vbo);
    if (m.ebo != 0) glDeleteBuffers(1, &m.ebo);
    if (m.texture != 0) glDeleteTextures(1, &m.texture);
    m.vao = m.vbo = m.ebo = m.texture = 0;
  }

  // Makes the context current on this thread for the scope and releases it afterwards, so a
  // renderer may be used from another thread later (never from two threads at once).
  class Current {
   public:
    explicit Current(const EglRenderer& r) : display_(r.display_) {
      CheckEgl(eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, r.context_) == EGL_TRUE,
               "eglMakeCurrent (surfaceless context)");
    }
    ~Current() { eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }
    Current(const Current&) = delete;
    Current& operator=(const Current&) = delete;

   private:
    EGLDisplay display_;
  };

  void CreateContext() {
    const char* extensions = eglQueryString(display_, EGL_EXTENSIONS);
    Require(HasExtension(extensions, "EGL_KHR_surfaceless_context"),
            "renderer: the EGL display lacks EGL_KHR_surfaceless_context");
    CheckEgl(eglBindAPI(EGL_OPENGL_API) == EGL_TRUE, "eglBindAPI(EGL_OPENGL_API)");
    EGLConfig config = ChooseConfig(display_);
    Require(config != nullptr, "renderer: eglChooseConfig found no configuration supporting desktop OpenGL");
    // OpenGL 4.5 core; 3.3 core as a fallback (the shaders and calls need only 3.3).
    for (const auto& version : {std::pair<int, int>{4, 5}, std::pair<int, int>{3, 3}}) {
      const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION, version.first,
                                           EGL_CONTEXT_MINOR_VERSION, version.second,
                                           EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                           EGL_NONE};
      context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, context_attributes);
      if (context_ != EGL_NO_CONTEXT) return;
    }
    CheckEgl(false, "eglCreateContext (OpenGL 4.5 or 3.3 core)");
  }

  void CreateProgram() {
    GLuint vs = CompileShader(GL_VERTEX_SHADER, kVertexShader, "vertex");
    GLuint fs = CompileShader(GL_FRAGMENT_SHADER, kFragmentShader, "fragment");
    program_ = glCreateProgram();
    glAttachShader(program_, vs);
    glAttachShader(program_, fs);
    glLinkProgram(program_);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = GL_FALSE;
    glGetProgramiv(program_, GL_LINK_STATUS, &ok);
    if (ok != GL_TRUE) {
      char log[2048] = {0};
      glGetProgramInfoLog(program_, sizeof(log) - 1, nullptr, log);
      Fail("renderer: linking the shader program failed: ", log);
    }
    CheckGl("glLinkProgram");
    const auto location = [this](const char* name) {
      const GLint l = glGetUniformLocation(program_, name);
      Require(l >= 0, "renderer: uniform ", name, " missing from the shader program");
      return l;
    };
    u_camera_from_object_ = location("u_camera_from_object");
    u_projection_ = location("u_projection");
    u_has_normals_ = location("u_has_normals");
    u_has_texture_ = location("u_has_texture");
    u_texture_ = location("u_texture");
    u_tint_ = location("u_tint");
    u_instance_id_ = location("u_instance_id");
    u_light_to_ = location("u_light_to");
    u_light_ = location("u_light");
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size_);
    CheckGl("glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE)");
  }

  // (Re)allocates the framebuffer when the image size changes.
  void EnsureFramebuffer(int width, int height) {
    if (fbo_ != 0 && width == fbo_width_ && height == fbo_height_) return;
    DeleteFramebuffer();
    glGenFramebuffers(1, &fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glGenRenderbuffers(4, renderbuffers_);
    const GLenum formats[4] = {GL_RGBA8, GL_R32F, GL_R16UI, GL_DEPTH_COMPONENT32F};
    const GLenum attachments[4] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2,
                                   GL_DEPTH_ATTACHMENT};
    for (int i = 0; i < 4; ++i) {
      glBindRenderbuffer(GL_RENDERBUFFER, renderbuffers_[i]);
      glRenderbufferStorage(GL_RENDERBUFFER, formats[i], width, height);  // no multisampling
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, attachments[i], GL_RENDERBUFFER, renderbuffers_[i]);
    }
    CheckGl("glRenderbufferStorage (framebuffer attachments)");
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      Fail("renderer: framebuffer ", width, "x", height, " incomplete (glCheckFramebufferStatus ",
           Hex(status), ")");
    }
    fbo_width_ = width;
    fbo_height_ = height;
  }

  RenderOutput Draw(const std::vector<RenderInstance>& instances, const Pose& camera_from_world,
                    const Intrinsics& intrinsics, const Light& light, bool with_color) {
    const std::string why = intrinsics.Check();
    Require(why.empty(), "renderer: invalid intrinsics: ", why);
    Require(camera_from_world.matrix().allFinite(), "renderer: camera_from_world is not finite");
    for (std::size_t i = 0; i < instances.size(); ++i) {
      const RenderInstance& r = instances[i];
      Require(r.mesh >= 0 && static_cast<std::size_t>(r.mesh) < meshes_.size(), "renderer: instance ", i,
              " refers to mesh ", r.mesh, " but ", meshes_.size(), " meshes were added");
      Require(r.instance_id >= 0 && r.instance_id <= 65535, "renderer: instance ", i, " has instance_id ",
              r.instance_id, " (0..65535 expected)");
      Require(r.world_from_object.matrix().allFinite() && r.tint.allFinite(), "renderer: instance ", i,
              " has a non-finite pose or tint");
    }
    Vec3d light_to = -light.direction_in_camera;
    Require(light_to.allFinite() && light_to.norm() > 0, "renderer: light direction must be finite and non-zero");
    Require(std::isfinite(light.ambient) && std::isfinite(light.diffuse) && std::isfinite(light.specular),
            "renderer: light ambient, diffuse and specular must be finite");
    light_to.normalize();

    Current current(*this);
    const int limit = std::min<int>(max_size_, 16384);  // 16384^2 already needs 3.7 GB of attachments
    Require(intrinsics.width <= limit && intrinsics.height <= limit, "renderer: image ", intrinsics.width, "x",
            intrinsics.height, " exceeds the limit of ", limit, " pixels per side");
    EnsureFramebuffer(intrinsics.width, intrinsics.height);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    const GLenum draw_buffers[3] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
    glDrawBuffers(3, draw_buffers);
    glViewport(0, 0, intrinsics.width, intrinsics.height);
    CheckGl("glDrawBuffers / glViewport");
    // Window coordinates keep the visual orientation of the OpenCV image (the y flip of the
    // projection is undone by the row flip on read back), so a face counter-clockwise seen from
    // outside is counter-clockwise in GL: GL_CCW front faces, the default.
    if (options_.cull_back_faces) {
      glEnable(GL_CULL_FACE);
      glFrontFace(GL_CCW);
      glCullFace(GL_BACK);
    } else {
      glDisable(GL_CULL_FACE);
    }
    glDisable(GL_BLEND);
    glDisable(GL_MULTISAMPLE);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDepthMask(GL_TRUE);
    CheckGl("glEnable / glDepthFunc (render state)");
    const GLfloat black[4] = {0, 0, 0, 1};
    const GLfloat zero_depth[4] = {0, 0, 0, 0};
    const GLuint zero_id[4] = {0, 0, 0, 0};
    glClearBufferfv(GL_COLOR, 0, black);
    glClearBufferfv(GL_COLOR, 1, zero_depth);
    glClearBufferuiv(GL_COLOR, 2, zero_id);
    glClearBufferfi(GL_DEPTH_STENCIL, 0, 1.0f, 0);
    CheckGl("glClearBuffer");

    glUseProgram(program_);
    const Mat4f projection = ProjectionFromIntrinsics(intrinsics, options_.z_near, options_.z_far);
    glUniformMatrix4fv(u_projection_, 1, GL_FALSE, projection.data());
    glUniform3f(u_light_to_, float(light_to.x()), float(light_to.y()), float(light_to.z()));
    glUniform3f(u_light_, float(light.ambient), float(light.diffuse), float(light.specular));
    glUniform1i(u_texture_, 0);
    glActiveTexture(GL_TEXTURE0);
    CheckGl("glUseProgram / glUniform (frame uniforms)");
    // Front to back (by the camera z of each mesh's bounding-box centre) so that the early depth
    // test skips shading of hidden fragments; stable, so the result stays deterministic.
    std::vector<std::pair<double, std::size_t>> order(instances.size());
    for (std::size_t i = 0; i < instances.size(); ++i) {
      const GpuMesh& mesh = meshes_[instances[i].mesh];
      const Vec3d centre = (0.5f * (mesh.bounds.min + mesh.bounds.max)).cast<double>();
      order[i] = {(camera_from_world * instances[i].world_from_object * centre).z(), i};
    }
    std::stable_sort(order.begin(), order.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& entry : order) {
      const RenderInstance& r = instances[entry.second];
      const GpuMesh& mesh = meshes_[r.mesh];
      const Mat4f camera_from_object = (camera_from_world * r.world_from_object).matrix().cast<float>();
      glUniformMatrix4fv(u_camera_from_object_, 1, GL_FALSE, camera_from_object.data());
      glUniform1i(u_has_normals_, mesh.has_normals ? 1 : 0);
      glUniform1i(u_has_texture_, mesh.texture != 0 ? 1 : 0);
      glUniform3f(u_tint_, r.tint.x(), r.tint.y(), r.tint.z());
      glUniform1ui(u_instance_id_, static_cast<GLuint>(r.instance_id));
      glBindTexture(GL_TEXTURE_2D, mesh.texture);
      glBindVertexArray(mesh.vao);
      glDrawElements(GL_TRIANGLES, mesh.index_count, mesh.index_type, nullptr);
    }
    glBindVertexArray(0);
    glBindTexture(GL_TEXTURE_2D, 0);
    CheckGl("glDrawElements");

    RenderOutput out;
    const int w = intrinsics.width, h = intrinsics.height;
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    // Formats that match the attachments (RGBA8 read as RGBA bytes, R32F as floats, R16UI as
    // unsigned shorts) take the drivers' copy paths; RGBA -> RGB and the row flip are done here.
    if (with_color) {
      rgba_.resize(static_cast<std::size_t>(w) * h * 4);
      glReadBuffer(GL_COLOR_ATTACHMENT0);
      glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba_.data());
      CheckGl("glReadPixels (colour)");
      out.color = ImageU8(w, h, 3);
      for (int v = 0; v < h; ++v) {
        const std::uint8_t* src = rgba_.data() + static_cast<std::size_t>(h - 1 - v) * w * 4;
        std::uint8_t* dst = out.color.data.data() + static_cast<std::size_t>(v) * w * 3;
        for (int u = 0; u < w; ++u) {
          dst[3 * u] = src[4 * u];
          dst[3 * u + 1] = src[4 * u + 1];
          dst[3 * u + 2] = src[4 * u + 2];
        }
      }
    }
    out.depth = ImageF(w, h, 1);
    glReadBuffer(GL_COLOR_ATTACHMENT1);
    glReadPixels(0, 0, w, h, GL_RED, GL_FLOAT, out.depth.data.data());
    CheckGl("glReadPixels (linear depth)");
    FlipRows(out.depth);
    out.instance = ImageU16(w, h, 1);
    glReadBuffer(GL_COLOR_ATTACHMENT2);
    glReadPixels(0, 0, w, h, GL_RED_INTEGER, GL_UNSIGNED_SHORT, out.instance.data.data());
    CheckGl("glReadPixels (instance ids)");
    FlipRows(out.instance);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    return out;
  }

  // glReadPixels returns the bottom row first; images store the top row first.
  template <typename T>
  static void FlipRows(Image<T>& image) {
    const std::size_t row = static_cast<std::size_t>(image.width) * image.channels;
    std::vector<T> tmp(row);
    for (int top = 0, bottom = image.height - 1; top < bottom; ++top, --bottom) {
      T* a = image.data.data() + top * row;
      T* b = image.data.data() + bottom * row;
      std::copy(a, a + row, tmp.data());
      std::copy(b, b + row, a);
      std::copy(tmp.data(), tmp.data() + row, b);
    }
  }

  void DeleteFramebuffer() {
    if (fbo_ != 0) {
      glDeleteFramebuffers(1, &fbo_);
      glDeleteRenderbuffers(4, renderbuffers_);
      fbo_ = 0;
      std::fill(renderbuffers_, renderbuffers_ + 4, 0u);
    }
  }

  void Destroy() {
    if (display_ == EGL_NO_DISPLAY) return;
    if (context_ != EGL_NO_CONTEXT) {
      if (eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_) == EGL_TRUE) {
        for (GpuMesh& m : meshes_) Release(m);
        DeleteFramebuffer();
        if (program_ != 0) glDeleteProgram(program_);
        program_ = 0;
        meshes_.clear();
        eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      }
      eglDestroyContext(display_, context_);
      context_ = EGL_NO_CONTEXT;
    }
    ReleaseDisplay(display_);
    display_ = EGL_NO_DISPLAY;
  }

  RendererOptions options_;
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  std::string description_;
  GLuint program_ = 0;
  GLint u_camera_from_object_ = -1, u_projection_ = -1, u_has_normals_ = -1, u_has_texture_ = -1, u_texture_ = -1,
        u_tint_ = -1, u_instance_id_ = -1, u_light_to_ = -1, u_light_ = -1;
  GLint max_size_ = 0;
  GLuint fbo_ = 0;
  GLuint renderbuffers_[4] = {0, 0, 0, 0};
  int fbo_width_ = 0, fbo_height_ = 0;
  std::vector<GpuMesh> meshes_;
  std::vector<std::uint8_t> rgba_;  // read-back buffer, reused between frames
};

}  // namespace

std::unique_ptr<Renderer> CreateRenderer(const RendererOptions& options) {
  return std::make_unique<EglRenderer>(options);
}

}  // namespace pickpose
