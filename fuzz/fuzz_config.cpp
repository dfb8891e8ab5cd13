// Config files (JSON, YAML): ReadConfigFile, then the sections applied to real options structs
// (type checks, unknown keys) and their Check(), as the CLI commands do.
// The first byte picks the format: even JSON, odd YAML.
#include "fuzz_util.h"
#include "pickpose/core/options.h"
#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/segmentation.h"
#include "pickpose/io/config.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  if (size < 1) return 0;
  const std::string path = fuzz::WriteInput(data[0] % 2 == 0 ? "config.json" : "config.yaml", data + 1, size - 1);
  fuzz::Expect([&] {
    const nlohmann::json config = ReadConfigFile(path);
    PpfOptions ppf;
    PpfModelOptions model;
    IcpOptions icp;
    PlaneRansacOptions plane;
    EuclideanClusterOptions cluster;
    OrganizedNormalOptions normals;
    // Each section independently: one bad section must not hide the parsing of the next.
    fuzz::Expect([&] { ApplyConfigSection(config, "ppf", ppf, path); RequireValid(ppf, "ppf"); });
    fuzz::Expect([&] { ApplyConfigSection(config, "ppf_model", model, path); RequireValid(model, "ppf_model"); });
    fuzz::Expect([&] { ApplyConfigSection(config, "icp", icp, path); RequireValid(icp, "icp"); });
    fuzz::Expect([&] { ApplyConfigSection(config, "plane_ransac", plane, path); RequireValid(plane, "plane"); });
    fuzz::Expect([&] { ApplyConfigSection(config, "euclidean_cluster", cluster, path); RequireValid(cluster, "c"); });
    fuzz::Expect([&] { ApplyConfigSection(config, "normals", normals, path); RequireValid(normals, "n"); });
  });
  return 0;
}
