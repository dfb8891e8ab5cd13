#include "pickpose/io/config.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/io/test_util.h"

namespace pickpose {
namespace {

using testing::TempDir;
using testing::WriteText;

struct ToyOptions {
  int iterations = 10;            // count
  double distance = 0.005;        // metres
  bool refine = true;
  std::string mode = "fast";
  std::vector<double> ids = {1, 2};
  template <class V> void Visit(V& v) {
    v("iterations", iterations, "count", "number of iterations");
    v("distance", distance, "m", "inlier distance");
    v("refine", refine, "-", "refine at the end");
    v("mode", mode, "-", "fast or slow");
    v("ids", ids, "-", "object ids");
  }
  std::string Check() const { return iterations > 0 ? "" : "iterations must be positive"; }
};

TEST(Config, YamlAndJsonGiveTheSameOptions) {
  TempDir dir;
  WriteText(dir.File("c.json"),
            R"({"toy": {"iterations": 20, "distance": 1e-3, "refine": false, "mode": "slow", "ids": [5, 6.5]}})");
  WriteText(dir.File("c.yaml"),
            "# comment\ntoy:\n  iterations: 20\n  distance: 1.0e-3\n  refine: false\n  mode: slow\n  ids: [5, 6.5]\n");
  WriteText(dir.File("c.yml"), "toy: {iterations: 20, distance: 0.001, refine: False, mode: 'slow', ids: [5, 6.5]}\n");
  const nlohmann::json j = ReadConfigFile(dir.File("c.json"));
  EXPECT_EQ(ReadConfigFile(dir.File("c.yaml")), j);
  EXPECT_EQ(ReadConfigFile(dir.File("c.yml")), j);
  for (const char* f : {"c.json", "c.yaml", "c.yml"}) {
    ToyOptions o;
    ApplyConfigSection(ReadConfigFile(dir.File(f)), "toy", o, f);
    EXPECT_EQ(o.iterations, 20);
    EXPECT_DOUBLE_EQ(o.distance, 0.001);
    EXPECT_FALSE(o.refine);
    EXPECT_EQ(o.mode, "slow");
    EXPECT_EQ(o.ids, (std::vector<double>{5, 6.5}));
  }
  ToyOptions untouched;
  ApplyConfigSection(j, "other", untouched, "c.json");
  EXPECT_EQ(untouched.iterations, 10);
}

TEST(Config, YamlScalarTypes) {
  TempDir dir;
  WriteText(dir.File("t.yaml"), "a: 3\nb: 3.5\nc: true\nd: '3'\ne: ~\nf: hello\ng: -7\nh: .inf\ni: nan\nj: \"true\"\n");
  const nlohmann::json j = ReadConfigFile(dir.File("t.yaml"));
  EXPECT_TRUE(j["a"].is_number_integer());
  EXPECT_TRUE(j["b"].is_number_float());
  EXPECT_TRUE(j["c"].is_boolean());
  EXPECT_TRUE(j["d"].is_string());
  EXPECT_TRUE(j["e"].is_null());
  EXPECT_EQ(j["f"], "hello");
  EXPECT_EQ(j["g"], -7);
  EXPECT_TRUE(std::isinf(j["h"].get<double>()));
  EXPECT_TRUE(j["i"].is_string());
  EXPECT_TRUE(j["j"].is_string());
  WriteText(dir.File("empty.yaml"), "");
  EXPECT_TRUE(ReadConfigFile(dir.File("empty.yaml")).empty());
}

TEST(Config, ErrorsNameFileSectionAndKey) {
  TempDir dir;
  ToyOptions o;
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"iteration", 3}}, o, "cell.yaml: toy"),
                    "cell.yaml: toy: unknown option 'iteration'");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"iterations", "many"}}, o, "cell.yaml: toy"),
                    "cell.yaml: toy.iterations: expected a value like 10");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"iterations", 2.5}}, o, "f: toy"), "toy.iterations");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"refine", 1}}, o, "f: toy"), "toy.refine");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"distance", true}}, o, "f: toy"), "toy.distance");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"ids", {1, "x"}}}, o, "f: toy"), "toy.ids");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json{{"mode", 3}}, o, "f: toy"), "toy.mode");
  EXPECT_ERROR_WITH(ApplyOptions(nlohmann::json(5), o, "f: toy"), "expected an object");
  EXPECT_EQ(o.iterations, 10);  // nothing applied on error
  ApplyOptions(nlohmann::json{{"iterations", 4.0}}, o, "f: toy");
  EXPECT_EQ(o.iterations, 4);

  WriteText(dir.File("bad.yaml"), "toy:\n  iterations: [1,\n");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("bad.yaml")), "bad.yaml: malformed YAML at line");
  WriteText(dir.File("dup.yaml"), "a: 1\na: 2\n");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("dup.yaml")), "appears twice");
  WriteText(dir.File("bad.json"), "{\"toy\": ");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("bad.json")), "bad.json: malformed JSON");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("c.toml")), "unknown config file extension");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("none.json")), "none.json");
}

// Found by fuzz_config: YAML accepts bytes that are no UTF-8 in keys and strings, and nlohmann's
// dump() (used for error messages) threw json::type_error 316, which escaped as a crash. Now the
// file is refused when read, and messages never throw.
TEST(Config, InvalidUtf8IsAnErrorNotACrash) {
  TempDir dir;
  // The crashing input, reduced: a section key with bytes 0xF1 0xDF 0xDF.
  WriteText(dir.File("bad.yaml"), "pp\xf1\xdf\xdf:\n  refine: false\nicp:\n  max_iterations_per_stage: 12\n");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("bad.yaml")), "bad.yaml: not valid UTF-8");
  WriteText(dir.File("value.yaml"), "toy:\n  mode: \"\xff\xfe\"\n");
  EXPECT_ERROR_WITH(ReadConfigFile(dir.File("value.yaml")), "value.yaml: not valid UTF-8");
  // JSON built in memory with such bytes (a caller's own JSON) still gives an Error message.
  ToyOptions o;
  nlohmann::json bad = nlohmann::json::object();
  bad["mode"] = std::string("\xc3\x28");
  bad["iterations"] = std::string("\xff");
  EXPECT_ERROR_WITH(ApplyOptions(bad, o, "mem: toy"), "toy.iterations");
  EXPECT_ERROR_WITH(ApplyConfigSection(nlohmann::json(std::string("\xff")), "toy", o, "mem"), "expected an object");
}

TEST(Config, DescribeAndToJson) {
  const nlohmann::json d = DescribeOptions(ToyOptions{});
  EXPECT_EQ(d["distance"]["default"], 0.005);
  EXPECT_EQ(d["distance"]["unit"], "m");
  EXPECT_EQ(d["iterations"]["doc"], "number of iterations");
  const nlohmann::json j = OptionsToJson(ToyOptions{});
  ToyOptions o;
  o.iterations = 99;
  ApplyOptions(j, o, "round trip");
  EXPECT_EQ(o.iterations, 10);
}

}  // namespace
}  // namespace pickpose
