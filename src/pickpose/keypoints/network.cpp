// pickpose/keypoints/network.cpp: the keypoint network in libtorch (network.h).
#include "pickpose/keypoints/network.h"

#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/io/config.h"
#include "pickpose/io/output.h"
#include "pickpose/keypoints/detector.h"  // kKeypointScoreFeatures

namespace pickpose {
namespace {

constexpr char kWeightsMagic[8] = {'P', 'I', 'C', 'K', 'P', 'K', 'N', '\0'};
constexpr char kCheckpointMagic[8] = {'P', 'I', 'C', 'K', 'P', 'K', 'C', '\0'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint64_t kMaxBlob = 1ull << 31;

std::uint64_t Fnv1a(const std::string& bytes, std::uint64_t h = 1469598103934665603ULL) {
  for (unsigned char c : bytes) { h ^= c; h *= 1099511628211ULL; }
  return h;
}

using torch::nn::BatchNorm2d;
using torch::nn::Conv2d;
using C = torch::nn::Conv2dOptions;

// conv + batch norm (+ ReLU in forward).
struct ConvBnImpl : torch::nn::Module {
  Conv2d conv{nullptr};
  BatchNorm2d bn{nullptr};
  ConvBnImpl(int in, int out, int stride, int dilation = 1) {
    conv = register_module("conv", Conv2d(C(in, out, 3).stride(stride).padding(dilation).dilation(dilation).bias(false)));
    bn = register_module("bn", BatchNorm2d(out));
  }
  torch::Tensor forward(const torch::Tensor& x) { return bn(conv(x)); }
};
TORCH_MODULE(ConvBn);

struct Net : torch::nn::Module {
  KeypointNetOptions o;
  ConvBn e1{nullptr}, e1b{nullptr}, e2{nullptr}, e3{nullptr}, d2{nullptr}, d1{nullptr};
  std::vector<ConvBn> res;
  Conv2d head{nullptr};

  explicit Net(const KeypointNetOptions& options) : o(options) {
    const int c = o.width;
    e1 = register_module("e1", ConvBn(3, c, 2));
    e1b = register_module("e1b", ConvBn(c, c, 1));
    e2 = register_module("e2", ConvBn(c, 2 * c, 2));
    e3 = register_module("e3", ConvBn(2 * c, 4 * c, 2));
    for (int b = 0; b < 2 * o.residual_blocks; ++b)
      res.push_back(register_module("r" + std::to_string(b), ConvBn(4 * c, 4 * c, 1, (b / 2) % 2 ? 2 : 1)));
    d2 = register_module("d2", ConvBn(4 * c + 2 * c, 2 * c, 1));
    d1 = register_module("d1", ConvBn(2 * c + c, 2 * c, 1));
    head = register_module("head", Conv2d(C(2 * c, 2 + 2 * o.keypoints, 1)));
  }
  torch::Tensor forward(torch::Tensor x) {
    x = (x - 0.45) / 0.25;  // inputs in [0, 1] -> roughly zero mean, unit spread
    torch::Tensor f1 = torch::relu(e1(x));
    f1 = torch::relu(f1 + e1b(f1));
    torch::Tensor f2 = torch::relu(e2(f1));
    torch::Tensor f = torch::relu(e3(f2));
    for (std::size_t b = 0; b + 1 < res.size(); b += 2) f = torch::relu(f + res[b + 1](torch::relu(res[b](f))));
    namespace F = torch::nn::functional;
    const auto up = [](const torch::Tensor& t, const torch::Tensor& like) {
      return F::interpolate(t, F::InterpolateFuncOptions()
                                   .size(std::vector<int64_t>{like.size(2), like.size(3)})
                                   .mode(torch::kBilinear)
                                   .align_corners(false));
    };
    f = torch::relu(d2(torch::cat({up(f, f2), f2}, 1)));
    f = torch::relu(d1(torch::cat({up(f, f1), f1}, 1)));
    return head(f);
  }
};

std::string SerializeModule(torch::nn::Module& m) {
  torch::serialize::OutputArchive archive;
  m.save(archive);
  std::ostringstream out;
  archive.save_to(out);
  return out.str();
}

void DeserializeModule(torch::nn::Module& m, const std::string& blob, const std::string& what) {
  try {
    std::istringstream in(blob);
    torch::serialize::InputArchive archive;
    archive.load_from(in);
    m.load(archive);
  } catch (const std::exception& e) {
    Fail(what, ": the network parameters do not load (", e.what(), ")");
  }
}

struct Out {
  std::ostream& s;
  template <class T> void Pod(const T& v) { s.write(reinterpret_cast<const char*>(&v), sizeof(T)); }
  void Blob(const std::string& b) { Pod(static_cast<std::uint64_t>(b.size())); s.write(b.data(), static_cast<std::streamsize>(b.size())); }
};
struct In {
  std::istream& s;
  const std::string& path;
  std::uint64_t remaining;
  template <class T> T Pod() {
    Require(remaining >= sizeof(T), path, ": truncated (", remaining, " bytes left, ", sizeof(T), " needed)");
    T v;
    s.read(reinterpret_cast<char*>(&v), sizeof(T));
    remaining -= sizeof(T);
    return v;
  }
  std::string Blob() {
    const auto n = Pod<std::uint64_t>();
    Require(n <= remaining && n <= kMaxBlob, path, ": truncated or corrupt (a block of ", n, " bytes, ", remaining, " left)");
    std::string b(n, '\0');
    s.read(b.data(), static_cast<std::streamsize>(n));
    remaining -= n;
    return b;
  }
  void Magic(const char (&expected)[8], const char* what) {
    Require(remaining >= 8, path, ": not a pickpose ", what, " (", remaining, " bytes)");
    char magic[8];
    s.read(magic, 8);
    remaining -= 8;
    Require(std::memcmp(magic, expected, 8) == 0, path, ": not a pickpose ", what, " (bad magic)");
  }
};

nlohmann::json Parse(const std::string& text, const std::string& what) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    Fail(what, " (", e.what(), ")");
  }
}

std::string ModelJson(const KeypointSet& set, int obj_id) {
  nlohmann::json j;
  j["obj_id"] = obj_id;
  j["mesh_sha256"] = set.mesh_sha256;
  j["keypoints_m"] = nlohmann::json::array();
  for (const Vec3f& p : set.points) j["keypoints_m"].push_back({p.x(), p.y(), p.z()});
  return j.dump();
}

void ReadModelJson(const std::string& text, const std::string& path, KeypointSet& set, int& obj_id) {
  const nlohmann::json j = Parse(text, path + ": corrupt model block");
  try {
    obj_id = j.at("obj_id").get<int>();
    set.mesh_sha256 = j.at("mesh_sha256").get<std::string>();
    set.points.clear();
    for (const auto& p : j.at("keypoints_m")) set.points.emplace_back(p.at(0).get<float>(), p.at(1).get<float>(), p.at(2).get<float>());
  } catch (const nlohmann::json::exception& e) {
    Fail(path, ": corrupt model block (", e.what(), ")");
  }
  const std::string problem = set.Check();
  Require(problem.empty(), path, ": invalid keypoints (", problem, ")");
}

// Loss of a batch (network.h): returns {total, mask cross-entropy, vector smooth-L1}.
std::array<torch::Tensor, 3> Loss(const torch::Tensor& out, const torch::Tensor& mask, const torch::Tensor& vectors) {
  const torch::Tensor logits = out.slice(1, 0, 2);
  const torch::Tensor pred = out.slice(1, 2, out.size(1));
  const torch::Tensor ce = torch::nn::functional::cross_entropy(logits, mask);
  const torch::Tensor w = mask.unsqueeze(1).to(torch::kFloat32);
  const torch::Tensor sl1 = torch::nn::functional::smooth_l1_loss(
      pred * w, vectors * w, torch::nn::functional::SmoothL1LossFuncOptions().reduction(torch::kSum));
  const torch::Tensor vl = sl1 / (w.sum() * static_cast<double>(pred.size(1)) + 1.0);  // PVNet: / mask pixels / 2K
  return {ce + vl, ce, vl};
}

}  // namespace

std::string KeypointNetOptions::Check() const {
  if (keypoints < 4 || keypoints > 64) return "keypoints must be in [4, 64]";
  if (width < 2 || width > 256) return "width must be in [2, 256]";
  if (residual_blocks < 0 || residual_blocks > 16) return "residual_blocks must be in [0, 16]";
  if (crop_size < 16 || crop_size > 1024 || crop_size % 8 != 0) return "crop_size must be a multiple of 8 in [16, 1024]";
  return "";
}

std::string KeypointTrainOptions::Check() const {
  if (epochs < 1 || epochs > 100000) return "epochs must be in [1, 100000]";
  if (batch < 1 || batch > 4096) return "batch must be in [1, 4096]";
  if (!(learning_rate > 0 && learning_rate < 1)) return "learning_rate must be in (0, 1)";
  return "";
}

struct KeypointNetwork::Impl {
  KeypointNetOptions options;
  KeypointSet keypoints;
  int obj_id = 0;
  std::shared_ptr<Net> net;
  std::string metadata = "{}";
  std::vector<double> score_calibration;  // from metadata's "score_calibration"
};

KeypointNetwork::KeypointNetwork(const KeypointNetOptions& options, const KeypointSet& keypoints, int obj_id, int seed)
    : impl_(std::make_unique<Impl>()) {
  RequireValid(options, "keypoint network options");
  const std::string problem = keypoints.Check();
  Require(problem.empty(), "keypoint network: invalid keypoints (", problem, ")");
  Require(static_cast<int>(keypoints.points.size()) == options.keypoints, "keypoint network: ", keypoints.points.size(),
          " keypoints given, the options say ", options.keypoints);
  impl_->options = options;
  impl_->keypoints = keypoints;
  impl_->obj_id = obj_id;
  torch::manual_seed(static_cast<std::uint64_t>(seed));
  impl_->net = std::make_shared<Net>(options);
  impl_->net->eval();
}
KeypointNetwork::KeypointNetwork(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KeypointNetwork::~KeypointNetwork() = default;
KeypointNetwork::KeypointNetwork(KeypointNetwork&&) noexcept = default;
KeypointNetwork& KeypointNetwork::operator=(KeypointNetwork&&) noexcept = default;

const KeypointNetOptions& KeypointNetwork::options() const { return impl_->options; }
const KeypointSet& KeypointNetwork::keypoints() const { return impl_->keypoints; }
int KeypointNetwork::obj_id() const { return impl_->obj_id; }
const std::string& KeypointNetwork::metadata() const { return impl_->metadata; }
namespace {
// metadata's "score_calibration": {"coefficients": [kKeypointScoreFeatures numbers], ...}.
std::vector<double> ScoreCalibrationOf(const nlohmann::json& metadata, const std::string& what) {
  if (!metadata.is_object() || !metadata.contains("score_calibration")) return {};
  const nlohmann::json& c = metadata["score_calibration"];
  Require(c.is_object() && c.contains("coefficients") && c["coefficients"].is_array(), what,
          ": score_calibration has no \"coefficients\" array");
  std::vector<double> w;
  for (const nlohmann::json& x : c["coefficients"]) {
    Require(x.is_number() && std::isfinite(x.get<double>()), what, ": score_calibration has a coefficient that is not a finite number");
    w.push_back(x.get<double>());
  }
  Require(w.size() == static_cast<std::size_t>(kKeypointScoreFeatures), what, ": score_calibration has ", w.size(),
          " coefficients, expected ", kKeypointScoreFeatures, " (intercept, overlap, iou, inlier_fraction, coarse_probability)");
  return w;
}
}  // namespace

void KeypointNetwork::set_metadata(const std::string& json) {
  const nlohmann::json j = Parse(json, "keypoint network metadata is not JSON");
  impl_->score_calibration = ScoreCalibrationOf(j, "keypoint network metadata");
  impl_->metadata = json;
}
const std::vector<double>& KeypointNetwork::score_calibration() const { return impl_->score_calibration; }
void KeypointNetwork::RequireMesh(const std::string& mesh_sha256, const std::string& mesh_name) const {
  RequireSameMesh(impl_->keypoints, mesh_sha256, mesh_name);
}

void KeypointNetwork::InitialiseFrom(const KeypointNetwork& trained, const std::string& what) {
  const KeypointNetOptions& a = impl_->options;
  const KeypointNetOptions& b = trained.impl_->options;
  Require(a.keypoints == b.keypoints && a.width == b.width && a.residual_blocks == b.residual_blocks &&
              a.crop_size == b.crop_size,
          what, ": a network of keypoints ", b.keypoints, ", width ", b.width, ", blocks ", b.residual_blocks, ", crop ",
          b.crop_size, " cannot initialise one of keypoints ", a.keypoints, ", width ", a.width, ", blocks ",
          a.residual_blocks, ", crop ", a.crop_size);
  torch::NoGradGuard no_grad;
  const auto from_params = trained.impl_->net->named_parameters(true);
  for (auto& p : impl_->net->named_parameters(true)) p.value().copy_(from_params[p.key()]);
  const auto from_buffers = trained.impl_->net->named_buffers(true);
  for (auto& p : impl_->net->named_buffers(true)) p.value().copy_(from_buffers[p.key()]);
}

double KeypointNetwork::MultiplyAdds(int width, int height) const {
  const double c = impl_->options.width, K = impl_->options.keypoints;
  const double p2 = (width / 2.0) * (height / 2.0), p4 = p2 / 4, p8 = p4 / 4;
  double macs = p2 * 9 * 3 * c + p2 * 9 * c * c + p4 * 9 * c * 2 * c + p8 * 9 * 2 * c * 4 * c;
  macs += 2.0 * impl_->options.residual_blocks * p8 * 9 * 4 * c * 4 * c;
  macs += p4 * 9 * 6 * c * 2 * c + p2 * 9 * 3 * c * 2 * c + p2 * 2 * c * (2 + 2 * K);
  return macs;
}

std::int64_t KeypointNetwork::Parameters() const {
  std::int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

KeypointNetOutput KeypointNetwork::Predict(const std::vector<float>& image, int width, int height) const {
  Require(width > 0 && height > 0 && width % 8 == 0 && height % 8 == 0, "keypoint network: input ", width, " x ", height,
          " (sides must be positive multiples of 8)");
  Require(image.size() == static_cast<std::size_t>(3) * width * height, "keypoint network: ", image.size(),
          " input values for 3 x ", width, " x ", height);
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::from_blob(const_cast<float*>(image.data()), {1, 3, height, width}, torch::kFloat32);
  const torch::Tensor out = impl_->net->forward(x);
  const int K = impl_->options.keypoints, w = width / 2, h = height / 2;
  const torch::Tensor prob = torch::softmax(out.slice(1, 0, 2), 1).select(1, 1).contiguous();
  // Planes (1, 2K, h, w) -> pixel-major (h, w, 2K): the layout of voting.h.
  const torch::Tensor vec = out.slice(1, 2, 2 + 2 * K).squeeze(0).permute({1, 2, 0}).contiguous();
  KeypointNetOutput o;
  o.foreground = ImageF(w, h, 1);
  std::memcpy(o.foreground.data.data(), prob.data_ptr<float>(), sizeof(float) * w * h);
  o.field = VectorField(w, h, K);
  std::memcpy(o.field.data.data(), vec.data_ptr<float>(), sizeof(float) * o.field.data.size());
  return o;
}

void KeypointNetwork::Save(const std::string& path) const {
  // Written beside and renamed (io/output.h): a full disk never leaves a truncated weights file
  // under the final name.
  RequireWritableOutput(path);
  std::ofstream file(StagingPath(path), std::ios::binary);
  Require(file.good(), path, ": cannot open for writing");
  Out w{file};
  file.write(kWeightsMagic, sizeof(kWeightsMagic));
  w.Pod(kVersion);
  const std::string options = OptionsToJson(impl_->options).dump(), model = ModelJson(impl_->keypoints, impl_->obj_id);
  const std::string params = SerializeModule(*impl_->net);
  w.Blob(options);
  w.Blob(model);
  w.Blob(impl_->metadata);
  w.Blob(params);
  w.Pod(Fnv1a(params, Fnv1a(impl_->metadata, Fnv1a(model, Fnv1a(options)))));
  file.close();
  if (!file.good()) {
    std::remove(StagingPath(path).c_str());
    Fail(path, ": write error (disk full?)");
  }
  CommitStaged(path);
}

KeypointNetwork KeypointNetwork::Load(const std::string& path) {
  std::ifstream file(path, std::ios::binary | std::ios::ate);
  Require(file.good(), path, ": cannot open the keypoint network weights");
  const auto size = static_cast<std::uint64_t>(file.tellg());
  file.seekg(0);
  In r{file, path, size};
  r.Magic(kWeightsMagic, "keypoint network weights file");
  const auto version = r.Pod<std::uint32_t>();
  Require(version == kVersion, path, ": weights file version ", version, ", this build reads version ", kVersion);
  const std::string options = r.Blob(), model = r.Blob(), metadata = r.Blob(), params = r.Blob();
  const auto checksum = r.Pod<std::uint64_t>();
  Require(checksum == Fnv1a(params, Fnv1a(metadata, Fnv1a(model, Fnv1a(options)))), path,
          ": corrupt weights (checksum mismatch)");
  Require(r.remaining == 0, path, ": ", r.remaining, " unexpected bytes at the end");
  auto impl = std::make_unique<Impl>();
  ApplyOptions(Parse(options, path + ": corrupt options block"), impl->options, path + ": options");
  RequireValid(impl->options, path + ": options");
  ReadModelJson(model, path, impl->keypoints, impl->obj_id);
  Require(static_cast<int>(impl->keypoints.points.size()) == impl->options.keypoints, path, ": ",
          impl->keypoints.points.size(), " keypoints for a network of ", impl->options.keypoints);
  impl->score_calibration = ScoreCalibrationOf(Parse(metadata, path + ": corrupt metadata block"), path);
  impl->metadata = metadata;
  impl->net = std::make_shared<Net>(impl->options);
  DeserializeModule(*impl->net, params, path);
  impl->net->eval();
  return KeypointNetwork(std::move(impl));
}

namespace {
struct Batch {
  torch::Tensor image, mask, vectors;
};
Batch MakeBatch(const KeypointTrainingData& data, int K, const std::vector<int>& ids, std::size_t b, std::size_t e,
                std::uint64_t stream_base) {
  const int S = data.size, s = S / 2;
  const long n = static_cast<long>(e - b);
  Batch out{torch::empty({n, 3, S, S}, torch::kFloat32), torch::empty({n, s, s}, torch::kLong),
            torch::empty({n, 2 * K, s, s}, torch::kFloat32)};
  float* img = out.image.data_ptr<float>();
  std::int64_t* msk = out.mask.data_ptr<std::int64_t>();
  float* vec = out.vectors.data_ptr<float>();
  KeypointSample sample;
  const std::size_t ni = 3ull * S * S, nm = static_cast<std::size_t>(s) * s, nv = 2ull * K * nm;
  for (std::size_t k = b; k < e; ++k) {
    data.make(stream_base + static_cast<std::uint64_t>(ids[k]), ids[k], sample);
    Require(sample.image.size() == ni && sample.mask.size() == nm && sample.vectors.size() == nv,
            "keypoint training: sample ", ids[k], " has the wrong size");
    const std::size_t j = k - b;
    std::memcpy(img + j * ni, sample.image.data(), ni * sizeof(float));
    for (std::size_t i = 0; i < nm; ++i) msk[j * nm + i] = sample.mask[i] ? 1 : 0;
    std::memcpy(vec + j * nv, sample.vectors.data(), nv * sizeof(float));
  }
  return out;
}
std::uint64_t EpochStream(int seed, int epoch, int count) {
  return (static_cast<std::uint64_t>(seed) << 40) + static_cast<std::uint64_t>(epoch) * static_cast<std::uint64_t>(count);
}
}  // namespace

std::vector<double> KeypointNetwork::EvaluateLoss(const KeypointTrainingData& data, std::uint64_t stream_base,
                                                  int samples) const {
  Require(data.count > 0 && data.make && data.size == impl_->options.crop_size, "keypoint loss: no data of the crop size");
  torch::NoGradGuard no_grad;
  std::vector<int> ids;
  for (int i = 0; i < samples; ++i) ids.push_back(i % data.count);
  double sum[3] = {0, 0, 0};
  for (std::size_t b = 0; b < ids.size(); b += 16) {
    const std::size_t e = std::min(ids.size(), b + 16);
    const Batch batch = MakeBatch(data, impl_->options.keypoints, ids, b, e, stream_base);
    const auto l = Loss(impl_->net->forward(batch.image), batch.mask, batch.vectors);
    for (int k = 0; k < 3; ++k) sum[k] += l[k].item<double>() * static_cast<double>(e - b);
  }
  return {sum[0] / ids.size(), sum[1] / ids.size(), sum[2] / ids.size()};
}

std::vector<KeypointEpochReport> KeypointNetwork::Train(const KeypointTrainingData& data,
                                                        const KeypointTrainOptions& training, const std::string& resume,
                                                        const std::function<void(const KeypointEpochReport&)>& on_epoch,
                                                        const std::function<void(int, int, int)>& on_step) {
  RequireValid(training, "keypoint training options");
  Require(data.size == impl_->options.crop_size, "keypoint training: samples of ", data.size, " px, the network's crop is ",
          impl_->options.crop_size);
  Require(data.count >= 1 && data.make, "keypoint training: no samples");
  Net& net = *impl_->net;
  torch::optim::Adam optimizer(net.parameters(), torch::optim::AdamOptions(training.learning_rate));
  const std::string options_json = OptionsToJson(impl_->options).dump();
  const std::string model_json = ModelJson(impl_->keypoints, impl_->obj_id);
  std::vector<KeypointEpochReport> history;
  int start = 0;
  if (!resume.empty()) {
    std::ifstream file(resume, std::ios::binary | std::ios::ate);
    Require(file.good(), resume, ": cannot open the checkpoint");
    const auto bytes = static_cast<std::uint64_t>(file.tellg());
    file.seekg(0);
    In r{file, resume, bytes};
    r.Magic(kCheckpointMagic, "keypoint training checkpoint");
    Require(r.Pod<std::uint32_t>() == kVersion, resume, ": checkpoint version differs from this build's");
    const std::string options = r.Blob(), model = r.Blob();
    Require(options == options_json, resume, ": the checkpoint is of another network (", options, ")");
    Require(model == model_json, resume, ": the checkpoint is of another object or mesh (", model.substr(0, 120), ")");
    const std::string params = r.Blob(), optim = r.Blob();
    start = r.Pod<std::int32_t>();
    Require(start >= 0 && start <= 100000, resume, ": corrupt epoch count");
    for (int e = 0; e < start; ++e) {
      KeypointEpochReport rep;
      rep.epoch = r.Pod<std::int32_t>();
      rep.loss = r.Pod<double>();
      rep.mask_loss = r.Pod<double>();
      rep.vector_loss = r.Pod<double>();
      rep.seconds = r.Pod<double>();
      rep.samples_per_second = r.Pod<double>();
      history.push_back(rep);
    }
    Require(r.Pod<std::uint64_t>() == Fnv1a(optim, Fnv1a(params)), resume, ": corrupt checkpoint (checksum mismatch)");
    Require(r.remaining == 0, resume, ": ", r.remaining, " unexpected bytes at the end");
    DeserializeModule(net, params, resume);
    try {
      std::istringstream in(optim);
      torch::serialize::InputArchive archive;
      archive.load_from(in);
      optimizer.load(archive);
    } catch (const std::exception& e) {
      Fail(resume, ": the optimiser state does not load (", e.what(), ")");
    }
  }
  const int K = impl_->options.keypoints;
  const int steps = (data.count + training.batch - 1) / training.batch;
  for (int epoch = start; epoch < training.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    double lr = training.learning_rate;
    if (epoch >= static_cast<int>(0.6 * training.epochs)) lr *= 0.5;
    if (epoch >= static_cast<int>(0.85 * training.epochs)) lr *= 0.5;
    for (auto& group : optimizer.param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    net.train();
    std::vector<int> order(static_cast<std::size_t>(data.count));
    for (int i = 0; i < data.count; ++i) order[static_cast<std::size_t>(i)] = i;
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(training.seed), static_cast<std::uint64_t>(epoch));
    for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.Below(static_cast<std::uint32_t>(i))]);
    const std::uint64_t stream = EpochStream(training.seed, epoch, data.count);
    double sum[3] = {0, 0, 0};
    int step = 0;
    for (std::size_t b = 0; b < order.size(); b += static_cast<std::size_t>(training.batch), ++step) {
      const std::size_t e = std::min(order.size(), b + static_cast<std::size_t>(training.batch));
      if (e - b < 2 && order.size() >= 2) continue;  // batch norm needs two samples
      const Batch batch = MakeBatch(data, K, order, b, e, stream);
      optimizer.zero_grad();
      const auto l = Loss(net.forward(batch.image), batch.mask, batch.vectors);
      l[0].backward();
      optimizer.step();
      for (int k = 0; k < 3; ++k) sum[k] += l[k].item<double>() * static_cast<double>(e - b);
      if (on_step) on_step(epoch + 1, step + 1, steps);
    }
    net.eval();
    KeypointEpochReport rep;
    rep.epoch = epoch + 1;
    rep.epochs = training.epochs;
    rep.loss = sum[0] / data.count;
    rep.mask_loss = sum[1] / data.count;
    rep.vector_loss = sum[2] / data.count;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rep.samples_per_second = data.count / std::max(rep.seconds, 1e-9);
    history.push_back(rep);
    if (!training.checkpoint.empty()) {
      // Staged and renamed (io/output.h): a crash or a full disk never leaves half a checkpoint.
      std::ostringstream file;
      {
        Out w{file};
        file.write(kCheckpointMagic, sizeof(kCheckpointMagic));
        w.Pod(kVersion);
        w.Blob(options_json);
        w.Blob(model_json);
        const std::string params = SerializeModule(net);
        torch::serialize::OutputArchive archive;
        optimizer.save(archive);
        std::ostringstream os;
        archive.save_to(os);
        const std::string optim = os.str();
        w.Blob(params);
        w.Blob(optim);
        w.Pod(static_cast<std::int32_t>(history.size()));
        for (const KeypointEpochReport& h : history) {
          w.Pod(static_cast<std::int32_t>(h.epoch));
          w.Pod(h.loss);
          w.Pod(h.mask_loss);
          w.Pod(h.vector_loss);
          w.Pod(h.seconds);
          w.Pod(h.samples_per_second);
        }
        w.Pod(Fnv1a(optim, Fnv1a(params)));
      }
      WriteFileStaged(training.checkpoint, file.str());
    }
    if (on_epoch) on_epoch(rep);
  }
  return history;
}

std::string DefaultKeypointWeightsPath(int obj_id) {
  char name[64];
  std::snprintf(name, sizeof(name), "/data/weights/keypoints_obj_%06d.pkw", obj_id);
  return std::string(PICKPOSE_SOURCE_DIR) + name;
}

KeypointNetwork LoadKeypointNetworkFor(int obj_id, const std::string& path, const std::string& mesh_path,
                                       const std::string& what) {
  const std::string file = path.empty() ? DefaultKeypointWeightsPath(obj_id) : path;
  Require(std::ifstream(file).good(), what, ": no ", path.empty() ? "shipped " : "", "weights for obj ", obj_id, " (", file,
          "; weights ship for the LM-O cat 6 and driller 8: train others with `pickpose train keypoints`, or give --weights)");
  KeypointNetwork net = KeypointNetwork::Load(file);
  Require(net.obj_id() == obj_id, file, ": weights of obj ", net.obj_id(), ", not obj ", obj_id);
  net.RequireMesh(MeshFileSha256(mesh_path), mesh_path);
  return net;
}

}  // namespace pickpose
