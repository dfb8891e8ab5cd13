// pickpose/keypoints/network.h: the keypoint network of PVNet (Peng et al. 2019; seed 001
// Sec. 3.2) redesigned for 2 CPU cores, trained in C++ with libtorch.
//
// Per output pixel: 2 segmentation logits (background, object) and 2K vector channels, the
// unit vectors v(p | x_k) of Eq. 1 towards the K keypoints. PVNet's ResNet-18 at 640 x 480
// (about 11 G multiply-adds) needs a GPU; this is a small encoder-decoder that runs on a crop
// (crop.h) and, for finding the crop, on the whole frame downscaled 4x (docs/keypoints.md):
//   e1  conv 3x3 stride 2, 3 -> c        1/2      e1b conv 3x3, c -> c (residual)   1/2
//   e2  conv 3x3 stride 2, c -> 2c       1/4
//   e3  conv 3x3 stride 2, 2c -> 4c      1/8
//   R residual blocks at 4c (two 3x3 convolutions each; dilation 1, 2, 1, 2, ...)   1/8
//   d2  upsample x2, concat e2, conv 3x3 -> 2c   1/4
//   d1  upsample x2, concat e1, conv 3x3 -> 2c   1/2
//   head conv 1x1 -> 2 + 2K                      1/2 (output grid = HalfWindow of the input)
// every convolution but the head followed by batch normalisation and a ReLU; c = width. Input:
// 3 planes (R, G, B) in [0, 1], height and width multiples of 8. Multiply-adds: MultiplyAdds().
// Loss (PVNet): cross-entropy of the segmentation over all output pixels plus the smooth-L1 of
// the predicted vectors against Eq. 1's unit vectors over the object's pixels (sum over the
// masked entries / (object pixels * 2K), as PVNet's code); the predicted vectors are not
// normalised (voting normalises them).
//
// Weights file: magic "PICKPKN\0", version, options (JSON), the model block (JSON: obj_id, the
// KeypointSet's points in metres and the mesh's sha256), metadata (JSON: provenance), the
// libtorch archive of the parameters, and an FNV-1a 64-bit checksum of the four blocks. A
// truncated or corrupt file is refused naming the file; RequireMesh refuses another mesh.
// No torch type appears here; the library never sets libtorch's thread count (the apps do).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/voting.h"

namespace pickpose {

struct KeypointNetOptions {
  int keypoints = 9;        // K (PVNet: 8 FPS points + the centre)
  int width = 16;           // c: channels of the first stage (then 2c, 4c)
  int residual_blocks = 2;  // R at 1/8 resolution
  int crop_size = 128;      // side of the crop the vectors are read from, pixels (multiple of 8)

  template <class V> void Visit(V& v) {
    v("keypoints", keypoints, "count", "keypoints K: the network has 2 + 2K output channels");
    v("width", width, "channels", "channels of the first stage (then twice and four times as many)");
    v("residual_blocks", residual_blocks, "count", "residual blocks at 1/8 resolution");
    v("crop_size", crop_size, "pixels", "side of the square crop the keypoint vectors are predicted on (multiple of 8)");
  }
  std::string Check() const;
};

struct KeypointTrainOptions {
  int epochs = 20;
  int batch = 16;               // samples per step
  double learning_rate = 1e-3;  // Adam; halved at 60 % and 85 % of the epochs
  int seed = 1;                 // the per-epoch shuffles and sample streams
  std::string checkpoint;       // written after every epoch when not empty (resumable)

  template <class V> void Visit(V& v) {
    v("epochs", epochs, "-", "training epochs");
    v("batch", batch, "samples", "mini-batch size");
    v("learning_rate", learning_rate, "-", "Adam learning rate (halved at 60 % and 85 % of the epochs)");
    v("seed", seed, "-", "seed of the shuffles and of the samples' augmentation streams");
    v("checkpoint", checkpoint, "-", "checkpoint file written after every epoch");
  }
  std::string Check() const;
};

// One training sample at input size S = `size` (output grid S/2).
struct KeypointSample {
  std::vector<float> image;          // 3 x S x S, planar RGB in [0, 1]
  std::vector<std::uint8_t> mask;    // (S/2)^2: 1 = object
  std::vector<float> vectors;        // 2K x (S/2)^2 planes (x_0, y_0, x_1, ...): Eq. 1 unit vectors, 0 off the object
};

// The training data: `count` samples, sample i of epoch e made by make(stream, i, sample) with
// stream = a number unique to (seed, epoch, i), so a resumed run sees the same samples.
struct KeypointTrainingData {
  int count = 0;
  int size = 128;  // S
  std::function<void(std::uint64_t stream, int index, KeypointSample& sample)> make;
};

struct KeypointEpochReport {
  int epoch = 0, epochs = 0;  // epoch is 1-based
  double loss = 0, mask_loss = 0, vector_loss = 0;  // means over the epoch's steps
  double seconds = 0, samples_per_second = 0;
};

// The network's prediction on an input of width x height: the output grid is half of it.
struct KeypointNetOutput {
  ImageF foreground;   // P(object) per output pixel (softmax of the 2 logits)
  VectorField field;   // the 2K vector channels per output pixel (voting.h layout)
};

// The shipped weights of an object: data/weights/keypoints_obj_%06d.pkw beside the sources (the
// file may not exist: weights ship for the LM-O cat and driller).
std::string DefaultKeypointWeightsPath(int obj_id);

class KeypointNetwork {
 public:
  // A randomly initialised network for the object `obj_id` with these keypoints (K must match
  // options.keypoints). Throws Error for invalid options or keypoints.
  KeypointNetwork(const KeypointNetOptions& options, const KeypointSet& keypoints, int obj_id, int seed = 1);
  ~KeypointNetwork();
  KeypointNetwork(KeypointNetwork&&) noexcept;
  KeypointNetwork& operator=(KeypointNetwork&&) noexcept;

  static KeypointNetwork Load(const std::string& path);
  void Save(const std::string& path) const;

  const KeypointNetOptions& options() const;
  const KeypointSet& keypoints() const;
  int obj_id() const;
  // Free-form JSON saved with the weights (command, seed, data, times). "{}" by default.
  // Its "score_calibration" member, when present, holds "coefficients": the logistic model of
  // the detector's score (detector.h, kKeypointScoreFeatures numbers); set_metadata and Load
  // refuse one of another length or with a non-finite number.
  const std::string& metadata() const;
  void set_metadata(const std::string& json);
  // The coefficients of metadata's "score_calibration" (empty when it has none).
  const std::vector<double>& score_calibration() const;
  // Throws Error when the weights belong to another mesh (RequireSameMesh, naming both hashes).
  void RequireMesh(const std::string& mesh_sha256, const std::string& mesh_name) const;

  // Copies every learned parameter and buffer of `trained` (a network of the same options,
  // typically another object's or an earlier run's) into this one: fine-tuning starts from it.
  // This network keeps its own keypoints, obj_id and mesh. Throws Error naming `what` when the
  // options differ.
  void InitialiseFrom(const KeypointNetwork& trained, const std::string& what);

  // Runs the network on 3 x height x width planar RGB floats in [0, 1] (crop.h SampleWindow);
  // width and height multiples of 8. Thread-safe.
  KeypointNetOutput Predict(const std::vector<float>& image, int width, int height) const;
  // Multiply-adds of one forward pass at width x height (convolutions only).
  double MultiplyAdds(int width, int height) const;
  std::int64_t Parameters() const;

  // Trains on `data` (Adam). With training.checkpoint set, the state after every epoch is written
  // there; `resume` (a checkpoint path, may be empty) continues from it (same options and
  // keypoints). on_step(epoch, step, steps) follows each step (1-based). Returns every epoch's
  // report, those before the resume included.
  std::vector<KeypointEpochReport> Train(const KeypointTrainingData& data, const KeypointTrainOptions& training,
                                         const std::string& resume = "",
                                         const std::function<void(const KeypointEpochReport&)>& on_epoch = {},
                                         const std::function<void(int epoch, int step, int steps)>& on_step = {});
  // The loss (and its parts) of the network in evaluation mode on samples of `data`.
  std::vector<double> EvaluateLoss(const KeypointTrainingData& data, std::uint64_t stream_base, int samples) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  explicit KeypointNetwork(std::unique_ptr<Impl> impl);
};

// The network of object `obj_id` from `path` (empty: DefaultKeypointWeightsPath), checked to
// be that object's and to belong to the mesh file `mesh_path` (by its sha256). Throws Error
// naming the file when it is missing, another object's or another mesh's; `what` prefixes the
// missing-file message (the command that looks).
KeypointNetwork LoadKeypointNetworkFor(int obj_id, const std::string& path, const std::string& mesh_path,
                                       const std::string& what = "keypoints");

}  // namespace pickpose
