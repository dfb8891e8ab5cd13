// pickpose/learn/autoencoder.cpp: Table 1's autoencoder in libtorch (autoencoder.h).
#include "pickpose/learn/autoencoder.h"

#include <torch/torch.h>

#include <chrono>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/io/config.h"
#include "pickpose/io/output.h"

namespace pickpose {
namespace {

constexpr char kWeightsMagic[8] = {'P', 'I', 'C', 'K', 'P', 'A', 'E', '\0'};
constexpr char kCheckpointMagic[8] = {'P', 'I', 'C', 'K', 'P', 'A', 'C', '\0'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint64_t kMaxBlob = 1ull << 31;  // 2 GiB: no sane weights file is larger

std::uint64_t Fnv1a(const std::string& bytes) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : bytes) { h ^= c; h *= 1099511628211ULL; }
  return h;
}

struct Net : torch::nn::Module {
  AutoencoderOptions o;
  torch::nn::Conv2d c1{nullptr}, c2{nullptr}, c3{nullptr}, c4{nullptr};
  torch::nn::ConvTranspose2d d1{nullptr}, d2{nullptr}, d3{nullptr}, d4{nullptr};

  explicit Net(const AutoencoderOptions& options) : o(options) {
    using C = torch::nn::Conv2dOptions;
    using T = torch::nn::ConvTranspose2dOptions;
    const int w = o.width, d = o.code_dim;
    c1 = register_module("c1", torch::nn::Conv2d(C(1, w, 3)));                       // 22 -> 20
    c2 = register_module("c2", torch::nn::Conv2d(C(w, w, 3)));                       // 20 -> 18
    c3 = register_module("c3", torch::nn::Conv2d(C(w, 2 * w, 3).stride(2).padding(1)));  // 18 -> 9
    c4 = register_module("c4", torch::nn::Conv2d(C(2 * w, d, 9)));                   // 9 -> 1
    d1 = register_module("d1", torch::nn::ConvTranspose2d(T(d, 2 * w, 9)));          // 1 -> 9
    d2 = register_module("d2", torch::nn::ConvTranspose2d(T(2 * w, w, 3).stride(2).padding(1).output_padding(1)));  // 9 -> 18
    d3 = register_module("d3", torch::nn::ConvTranspose2d(T(w, w, 3)));              // 18 -> 20
    d4 = register_module("d4", torch::nn::ConvTranspose2d(T(w, 1, 3)));              // 20 -> 22
  }
  torch::Tensor Encode(torch::Tensor x) {
    x = torch::relu(c1(x));
    torch::Tensor y = c2(x);
    if (o.residual) y = y + x.slice(2, 1, 19).slice(3, 1, 19);  // centre crop 20 -> 18
    x = torch::relu(y);
    x = torch::relu(c3(x));
    return c4(x);  // linear code (Table 1's ReLU here leaves dead, all-zero codes: header)
  }
  torch::Tensor Decode(torch::Tensor z) {
    torch::Tensor y = torch::relu(d1(z));
    y = torch::relu(d2(y));
    torch::Tensor u = d3(y);
    if (o.residual) u = u + torch::constant_pad_nd(y, {1, 1, 1, 1});  // 18 -> 20
    y = torch::relu(u);
    return torch::sigmoid(d4(y));  // Table 1 says ReLU; a ReLU output dies at initialisation
  }
  torch::Tensor forward(torch::Tensor x) { return Decode(Encode(x)); }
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

// Binary helpers with size checks (a truncated file names itself).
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
};

torch::Tensor ToTensor(const float* data, std::size_t n, int size) {
  return torch::from_blob(const_cast<float*>(data), {static_cast<long>(n), 1, size, size}, torch::kFloat32).clone();
}

}  // namespace

std::string AutoencoderOptions::Check() const {
  if (code_dim < 1 || code_dim > 1024) return "code_dim must be in [1, 1024]";
  if (width < 1 || width > 1024) return "width must be in [1, 1024]";
  if (patch_size != 22) return "patch_size must be 22 (Table 1's layer sizes)";
  return "";
}

std::string TrainOptions::Check() const {
  if (epochs < 1 || epochs > 100000) return "epochs must be in [1, 100000]";
  if (batch < 1 || batch > 65536) return "batch must be in [1, 65536]";
  if (!(learning_rate > 0 && learning_rate < 1)) return "learning_rate must be in (0, 1)";
  if (!(validation_fraction >= 0 && validation_fraction < 0.5)) return "validation_fraction must be in [0, 0.5)";
  return "";
}

void PatchPairs::Add(const std::vector<float>& input, const std::vector<float>& target) {
  const std::size_t cells = static_cast<std::size_t>(size) * size;
  Require(input.size() == cells && target.size() == cells, "patch pairs: a patch of ", input.size(), " / ",
          target.size(), " values, expected ", cells);
  inputs.insert(inputs.end(), input.begin(), input.end());
  targets.insert(targets.end(), target.begin(), target.end());
}

struct PatchAutoencoder::Impl {
  AutoencoderOptions options;
  std::shared_ptr<Net> net;
  std::string metadata = "{}";
};

PatchAutoencoder::PatchAutoencoder(const AutoencoderOptions& options, int seed) : impl_(std::make_unique<Impl>()) {
  RequireValid(options, "autoencoder options");
  impl_->options = options;
  torch::manual_seed(static_cast<std::uint64_t>(seed));
  impl_->net = std::make_shared<Net>(options);
  impl_->net->eval();
}
PatchAutoencoder::PatchAutoencoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PatchAutoencoder::~PatchAutoencoder() = default;
PatchAutoencoder::PatchAutoencoder(PatchAutoencoder&&) noexcept = default;
PatchAutoencoder& PatchAutoencoder::operator=(PatchAutoencoder&&) noexcept = default;

const AutoencoderOptions& PatchAutoencoder::options() const { return impl_->options; }
const std::string& PatchAutoencoder::metadata() const { return impl_->metadata; }
void PatchAutoencoder::set_metadata(const std::string& json) {
  try {
    const nlohmann::json parsed = nlohmann::json::parse(json);  // only whether it parses
    (void)parsed;
  } catch (const nlohmann::json::exception& e) {
    Fail("autoencoder metadata is not JSON (", e.what(), ")");
  }
  impl_->metadata = json;
}

double PatchAutoencoder::EncoderMultiplyAdds() const {
  const double w = impl_->options.width, d = impl_->options.code_dim;
  return 20 * 20 * 9 * w + 18 * 18 * 9 * w * w + 9 * 9 * 9 * w * 2 * w + 81 * 2 * w * d;
}

Eigen::MatrixXf PatchAutoencoder::Encode(const float* patches, std::size_t n) const {
  const int size = impl_->options.patch_size, d = impl_->options.code_dim;
  Eigen::MatrixXf codes(static_cast<Eigen::Index>(n), d);
  if (n == 0) return codes;
  torch::NoGradGuard no_grad;
  const torch::Tensor z = impl_->net->Encode(ToTensor(patches, n, size)).reshape({static_cast<long>(n), d}).contiguous();
  // Eigen is column-major: copied element by element from the row-major tensor.
  const float* src = z.data_ptr<float>();
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < d; ++k) codes(static_cast<Eigen::Index>(i), k) = src[i * d + k];
  return codes;
}

std::vector<float> PatchAutoencoder::Reconstruct(const float* patches, std::size_t n) const {
  const int size = impl_->options.patch_size;
  if (n == 0) return {};
  torch::NoGradGuard no_grad;
  const torch::Tensor y = impl_->net->forward(ToTensor(patches, n, size)).contiguous();
  const float* p = y.data_ptr<float>();
  return std::vector<float>(p, p + n * size * size);
}

void PatchAutoencoder::Save(const std::string& path) const {
  // Written beside and renamed (io/output.h): a full disk never leaves a truncated weights file
  // under the final name.
  RequireWritableOutput(path);
  std::ofstream file(StagingPath(path), std::ios::binary);
  Require(file.good(), path, ": cannot open for writing");
  Out w{file};
  file.write(kWeightsMagic, sizeof(kWeightsMagic));
  w.Pod(kVersion);
  w.Blob(OptionsToJson(impl_->options).dump());
  w.Blob(impl_->metadata);
  const std::string params = SerializeModule(*impl_->net);
  w.Blob(params);
  w.Pod(Fnv1a(params));
  file.close();
  if (!file.good()) {
    std::remove(StagingPath(path).c_str());
    Fail(path, ": write error (disk full?)");
  }
  CommitStaged(path);
}

PatchAutoencoder PatchAutoencoder::Load(const std::string& path) {
  std::ifstream file(path, std::ios::binary | std::ios::ate);
  Require(file.good(), path, ": cannot open the patch autoencoder weights");
  const auto size = static_cast<std::uint64_t>(file.tellg());
  file.seekg(0);
  In r{file, path, size};
  Require(size >= sizeof(kWeightsMagic), path, ": not a pickpose patch autoencoder file (", size, " bytes)");
  char magic[8];
  file.read(magic, sizeof(magic));
  r.remaining -= sizeof(magic);
  Require(std::memcmp(magic, kWeightsMagic, sizeof(magic)) == 0, path, ": not a pickpose patch autoencoder file (bad magic)");
  const auto version = r.Pod<std::uint32_t>();
  Require(version == kVersion, path, ": weights file version ", version, ", this build reads version ", kVersion);
  auto impl = std::make_unique<Impl>();
  nlohmann::json options_json;
  try {
    options_json = nlohmann::json::parse(r.Blob());
  } catch (const nlohmann::json::exception& e) {
    Fail(path, ": corrupt options block (", e.what(), ")");
  }
  ApplyOptions(options_json, impl->options, path + ": options");
  RequireValid(impl->options, path + ": options");
  impl->metadata = r.Blob();
  try {
    const nlohmann::json parsed = nlohmann::json::parse(impl->metadata);  // only whether it parses
    (void)parsed;
  } catch (const nlohmann::json::exception& e) {
    Fail(path, ": corrupt metadata block (", e.what(), ")");
  }
  const std::string params = r.Blob();
  const auto checksum = r.Pod<std::uint64_t>();
  // Kept in fuzz builds: the checksum covers the parameters only, so mutated headers and JSON blocks
  // still reach their parsing, while libtorch, whose archive reader crashes on damaged bytes
  // (found by fuzz_autoencoder_weights), only ever sees parameters that this build wrote.
  Require(checksum == Fnv1a(params), path, ": corrupt weights (checksum mismatch)");
  Require(r.remaining == 0, path, ": ", r.remaining, " unexpected bytes at the end");
  impl->net = std::make_shared<Net>(impl->options);
  DeserializeModule(*impl->net, params, path);
  impl->net->eval();
  return PatchAutoencoder(std::move(impl));
}

std::vector<EpochReport> PatchAutoencoder::Train(const PatchPairs& data, const TrainOptions& training,
                                                 const std::string& resume,
                                                 const std::function<void(const EpochReport&)>& on_epoch) {
  RequireValid(training, "training options");
  const int size = impl_->options.patch_size;
  Require(data.size == size, "training: patches of ", data.size, " cells per side, the network takes ", size);
  const std::size_t n = data.count();
  Require(n >= 2 && data.targets.size() == data.inputs.size(), "training: need at least 2 samples with targets, got ", n);
  for (float v : data.inputs) Require(std::isfinite(v), "training: a non-finite input patch value");
  for (float v : data.targets) Require(std::isfinite(v), "training: a non-finite target patch value");
  Net& net = *impl_->net;
  torch::optim::Adam optimizer(net.parameters(), torch::optim::AdamOptions(training.learning_rate));
  std::vector<EpochReport> history;
  int start = 0;
  if (!resume.empty()) {
    std::ifstream file(resume, std::ios::binary | std::ios::ate);
    Require(file.good(), resume, ": cannot open the checkpoint");
    const auto bytes = static_cast<std::uint64_t>(file.tellg());
    file.seekg(0);
    In r{file, resume, bytes};
    char magic[8];
    Require(bytes >= sizeof(magic), resume, ": not a checkpoint");
    file.read(magic, sizeof(magic));
    r.remaining -= sizeof(magic);
    Require(std::memcmp(magic, kCheckpointMagic, sizeof(magic)) == 0, resume, ": not a pickpose training checkpoint (bad magic)");
    Require(r.Pod<std::uint32_t>() == kVersion, resume, ": checkpoint version differs from this build's");
    const std::string options = r.Blob();
    Require(options == OptionsToJson(impl_->options).dump(), resume, ": the checkpoint is of another network (",
            options, ")");
    const std::string params = r.Blob(), optim = r.Blob();
    start = r.Pod<std::int32_t>();
    const auto epochs = r.Pod<std::uint32_t>();
    Require(epochs == static_cast<std::uint32_t>(start) && start >= 0 && start <= 100000, resume, ": corrupt epoch count");
    for (int e = 0; e < start; ++e) {
      EpochReport rep;
      rep.epoch = r.Pod<std::int32_t>();
      rep.train_loss = r.Pod<double>();
      rep.validation_loss = r.Pod<double>();
      rep.seconds = r.Pod<double>();
      rep.samples_per_second = r.Pod<double>();
      history.push_back(rep);
    }
    Require(r.Pod<std::uint64_t>() == Fnv1a(params) + Fnv1a(optim), resume, ": corrupt checkpoint (checksum mismatch)");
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
  // Held-out samples: a fixed subset (every k-th), the same on resume.
  std::vector<std::size_t> train_ids, val_ids;
  const std::size_t every = training.validation_fraction > 0 ? static_cast<std::size_t>(std::max(2.0, 1.0 / training.validation_fraction)) : 0;
  for (std::size_t i = 0; i < n; ++i) ((every && i % every == every - 1) ? val_ids : train_ids).push_back(i);
  const std::size_t cells = static_cast<std::size_t>(size) * size;
  const auto batch_tensor = [&](const std::vector<float>& src, const std::vector<std::size_t>& ids, std::size_t b,
                                std::size_t e) {
    torch::Tensor t = torch::empty({static_cast<long>(e - b), 1, size, size}, torch::kFloat32);
    float* dst = t.data_ptr<float>();
    for (std::size_t k = b; k < e; ++k) std::memcpy(dst + (k - b) * cells, src.data() + ids[k] * cells, cells * sizeof(float));
    return t;
  };
  for (int epoch = start; epoch < training.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    net.train();
    std::vector<std::size_t> order = train_ids;
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(training.seed), static_cast<std::uint64_t>(epoch));
    for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.Below(static_cast<std::uint32_t>(i))]);
    double sum = 0;
    for (std::size_t b = 0; b < order.size(); b += static_cast<std::size_t>(training.batch)) {
      const std::size_t e = std::min(order.size(), b + static_cast<std::size_t>(training.batch));
      const torch::Tensor x = batch_tensor(data.inputs, order, b, e), target = batch_tensor(data.targets, order, b, e);
      optimizer.zero_grad();
      const torch::Tensor loss = torch::mse_loss(net.forward(x), target);  // Eq. 3 up to the constant 2 / cells
      loss.backward();
      optimizer.step();
      sum += loss.item<double>() * static_cast<double>(e - b);
    }
    net.eval();
    EpochReport rep;
    rep.epoch = epoch + 1;
    rep.epochs = training.epochs;
    rep.train_loss = sum / static_cast<double>(order.size());
    if (!val_ids.empty()) {
      torch::NoGradGuard no_grad;
      double vs = 0;
      for (std::size_t b = 0; b < val_ids.size(); b += 256) {
        const std::size_t e = std::min(val_ids.size(), b + 256);
        vs += torch::mse_loss(net.forward(batch_tensor(data.inputs, val_ids, b, e)), batch_tensor(data.targets, val_ids, b, e))
                  .item<double>() * static_cast<double>(e - b);
      }
      rep.validation_loss = vs / static_cast<double>(val_ids.size());
    }
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rep.samples_per_second = static_cast<double>(order.size()) / std::max(rep.seconds, 1e-9);
    history.push_back(rep);
    if (!training.checkpoint.empty()) {
      // Staged and renamed (io/output.h): a crash or a full disk never leaves half a checkpoint.
      std::ostringstream file;
      {
        Out w{file};
        file.write(kCheckpointMagic, sizeof(kCheckpointMagic));
        w.Pod(kVersion);
        w.Blob(OptionsToJson(impl_->options).dump());
        const std::string params = SerializeModule(net);
        torch::serialize::OutputArchive archive;
        optimizer.save(archive);
        std::ostringstream os;
        archive.save_to(os);
        const std::string optim = os.str();
        w.Blob(params);
        w.Blob(optim);
        w.Pod(static_cast<std::int32_t>(epoch + 1));
        w.Pod(static_cast<std::uint32_t>(history.size()));
        for (const EpochReport& h : history) {
          w.Pod(static_cast<std::int32_t>(h.epoch));
          w.Pod(h.train_loss);
          w.Pod(h.validation_loss);
          w.Pod(h.seconds);
          w.Pod(h.samples_per_second);
        }
        w.Pod(Fnv1a(params) + Fnv1a(optim));
      }
      WriteFileStaged(training.checkpoint, file.str());
    }
    if (on_epoch) on_epoch(rep);
  }
  return history;
}

void SetTorchThreads(int n) {
  if (n > 0) torch::set_num_threads(n);
}

void NormalizeRows(Eigen::MatrixXf& codes) {
  for (Eigen::Index i = 0; i < codes.rows(); ++i) {
    const float norm = codes.row(i).norm();
    if (norm > 0) codes.row(i) /= norm;
  }
}

}  // namespace pickpose
