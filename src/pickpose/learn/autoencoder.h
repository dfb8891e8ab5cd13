// pickpose/learn/autoencoder.h: the plank paper's convolutional autoencoder (Sec. 2, Table 1),
// trained in C++ with libtorch, whose encoder turns a 22 x 22 patch (patch.h) into a texture code.
//
// Table 1 (width W = 128, code D = 32; every layer ReLU):
//   encoder  conv 3x3 -> 20x20xW, conv 3x3 -> 18x18xW, conv 3x3 stride 2 -> 9x9x2W, conv 9x9 -> 1x1xD
//   decoder  tconv 9x9 -> 9x9x2W, tconv 3x3 stride 2 -> 18x18xW, tconv 3x3 -> 20x20xW, tconv 3x3 -> 22x22
// Residual connections (Sec. 2 names them, not their placement): with `residual`, the second
// convolution adds the centre crop of its input (20x20 -> 18x18) and the mirrored third
// transposed convolution adds its input zero-padded (18x18 -> 20x20). One grey channel (the
// patch sampler's contrast-normalised grey; colour would tie codes to lighting and species).
// Two departures from Table 1's activations, both because a ReLU there stops training (seen in
// learn_autoencoder_test: the loss stays at the patches' variance): the code layer is linear
// (a ReLU code goes all-zero for many patches, and a zero code has no direction to match), and
// the output layer is a sigmoid (patches lie in [0, 1]; a ReLU output is 0 from the first step).
// Loss: Eq. 3, E = 1/(2n) sum_i |y_i - x'_i|^2 over the n samples of a batch, x' the expected
// patch (the same surface point seen from another view, or the clean scan); reported per cell.
// The code is the encoder's output; LPPPF matches unit-normalised codes (Eq. 7).
//
// Weights file: magic "PICKPAE\0", version, options (JSON), metadata (JSON), the libtorch
// archive of the parameters and an FNV-1a 64-bit checksum of it; a truncated or corrupt file is refused.
// The library never sets libtorch's thread count (CONVENTIONS.md): the apps do.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace pickpose {

struct AutoencoderOptions {
  int code_dim = 32;     // D: code size (Fig. 16: 16, 32, 64, 128)
  int width = 128;       // W: channels of the first two convolutions (Table 1: 128)
  bool residual = true;  // the two skip connections described above
  int patch_size = 22;   // input side; Table 1's layer sizes need 22

  template <class V> void Visit(V& v) {
    v("code_dim", code_dim, "-", "texture code size (Table 1: 32)");
    v("width", width, "channels", "channels of the first convolutions (Table 1: 128)");
    v("residual", residual, "-", "skip connections around the second convolution and its mirror");
    v("patch_size", patch_size, "cells", "patch side (Table 1: 22)");
  }
  std::string Check() const;
};

struct TrainOptions {
  int epochs = 160;              // Sec. 5.1: 160
  int batch = 64;                // samples per step (the paper's "full batch" is one step per epoch)
  double learning_rate = 1e-3;   // Adam
  int seed = 1;                  // initialisation and the per-epoch shuffles
  double validation_fraction = 0.05;  // held-out samples for the validation loss (0: none)
  std::string checkpoint;        // written after every epoch when not empty (resumable)

  template <class V> void Visit(V& v) {
    v("epochs", epochs, "-", "training epochs (plank paper: 160)");
    v("batch", batch, "samples", "mini-batch size");
    v("learning_rate", learning_rate, "-", "Adam learning rate");
    v("seed", seed, "-", "seed of the initialisation and the shuffles");
    v("validation_fraction", validation_fraction, "1", "fraction of the samples held out for the validation loss");
    v("checkpoint", checkpoint, "-", "checkpoint file written after every epoch");
  }
  std::string Check() const;
};

// Training samples: pairs (input patch, expected patch), each patch_size^2 floats.
struct PatchPairs {
  int size = 22;
  std::vector<float> inputs, targets;
  std::size_t count() const { return size > 0 ? inputs.size() / (static_cast<std::size_t>(size) * size) : 0; }
  void Add(const std::vector<float>& input, const std::vector<float>& target);
};

struct EpochReport {
  int epoch = 0, epochs = 0;      // epoch is 1-based
  double train_loss = 0;          // mean squared error per cell over the epoch
  double validation_loss = -1;    // on the held-out samples (-1: none)
  double seconds = 0;             // wall time of the epoch
  double samples_per_second = 0;
};

class PatchAutoencoder {
 public:
  // A randomly initialised network (libtorch's default initialisation under `seed`).
  explicit PatchAutoencoder(const AutoencoderOptions& options = {}, int seed = 1);
  ~PatchAutoencoder();
  PatchAutoencoder(PatchAutoencoder&&) noexcept;
  PatchAutoencoder& operator=(PatchAutoencoder&&) noexcept;

  static PatchAutoencoder Load(const std::string& path);
  void Save(const std::string& path) const;

  const AutoencoderOptions& options() const;
  // Free-form JSON text saved with the weights (the patch options the network was trained on,
  // and the provenance: command, seed, data, time). "{}" by default.
  const std::string& metadata() const;
  void set_metadata(const std::string& json);
  // Codes of `n` patches (n x patch_size^2 floats, row-major): n x code_dim. Thread-safe.
  Eigen::MatrixXf Encode(const float* patches, std::size_t n) const;
  // Reconstructions of `n` patches (n x patch_size^2 floats).
  std::vector<float> Reconstruct(const float* patches, std::size_t n) const;
  // Multiply-adds of the encoder per patch.
  double EncoderMultiplyAdds() const;

  // Trains on `data` (Eq. 3, Adam). With training.checkpoint set, the state after each epoch is
  // written there; `resume` (a checkpoint path, may be empty) continues a run from it (the
  // options must match). `on_epoch` is called after every epoch. Returns every epoch's report
  // (those of the resumed run's earlier epochs included).
  std::vector<EpochReport> Train(const PatchPairs& data, const TrainOptions& training, const std::string& resume = "",
                                 const std::function<void(const EpochReport&)>& on_epoch = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  explicit PatchAutoencoder(std::unique_ptr<Impl> impl);
};

// Sets libtorch's intra-op thread count. For the apps only (CONVENTIONS.md: the library never
// sets process-wide thread counts); n <= 0 leaves libtorch's default.
void SetTorchThreads(int n);

// Rows scaled to unit length (zero rows stay zero).
void NormalizeRows(Eigen::MatrixXf& codes);

}  // namespace pickpose
