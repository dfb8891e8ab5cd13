// `pickpose train patches`: trains the plank paper's patch autoencoder (Sec. 5.1) in C++.
//   pickpose train patches --out WEIGHTS [--dataset VIEWS] [--textures DIR] [--code-dim 32]
//       [--width 128] [--epochs 160] [--resume CHECKPOINT]
// Samples: view pairs of a simulated plank dataset (25 %) and board scans (75 %); the scans'
// boards are procedural (seeds training alone uses) or cut from the photos in --textures.
// Only flags, options structs and library calls here (apps/pickpose/command.h).
#if defined(PICKPOSE_HAS_LEARN) && defined(PICKPOSE_HAS_SIM) && defined(PICKPOSE_SIM_GENERATOR)

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/config.h"
#include "pickpose/io/output.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch_dataset.h"
#include "pickpose/sim/content.h"
#include "pickpose/sim/generator.h"
#include "pickpose/sim/textures.h"
#ifdef PICKPOSE_HAS_KEYPOINTS_NET
#include "pickpose/io/mesh_io.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/network.h"
#include "pickpose/keypoints/training_data.h"
#endif

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;

struct TrainArgs {
  std::string out, dataset, textures, resume, checkpoint, loss_csv, config;
  AutoencoderOptions network;
  TrainOptions training;
  PatchOptions patch;
  int view_pairs = 4000, scans = 12000, boards = 100, view_scenes = 20, seed = 1;
  bool quiet = false;
};

// The training boards' scans: procedural planks (Rng streams no pile uses: seed + 1000003) or
// planks cut from the board photos in `textures`.
std::vector<Mesh> ScanBoards(const TrainArgs& a) {
  std::vector<Mesh> meshes;
  PlankOptions plank;
  WoodPhotoLibrary photos;
  if (!a.textures.empty()) photos = LoadWoodPhotos(a.textures);
  for (int k = 0; k < a.boards; ++k) {
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(a.seed) + 1000003ULL, static_cast<std::uint64_t>(k));
    if (!a.textures.empty()) {
      meshes.push_back(MakePhotoPlank(plank, photos, rng).mesh);
    } else {
      WoodOptions wood;
      wood.palette = k % 2 == 0 ? "red pine" : "camphor pine";
      meshes.push_back(MakeProceduralPlank(plank, wood, rng).mesh);
    }
  }
  return meshes;
}

void RunTrainPatches(TrainArgs a) {
  RequireValid(a.network, "network options");
  RequireValid(a.training, "training options");
  RequireValid(a.patch, "patch options");
  RequireWritableOutput(a.out);  // before hours of training, not after
  Require(a.view_pairs >= 0 && a.scans >= 0 && a.view_pairs + a.scans >= 2, "--view-pairs and --scans must give at least 2 samples");
  Require(a.boards >= 1, "--boards must be at least 1");
  SetTorchThreads(RequestedThreads());
  const auto t0 = std::chrono::steady_clock::now();
  std::string views = a.dataset;
  if (views.empty() && a.view_pairs > 0) {
    // Views of piles from seeds the benchmark never uses (docs/planks.md).
    views = a.out + ".views";
    if (!fs::exists(fs::path(views) / "models" / "models_info.json")) {
      DatasetOptions d;
      d.out_dir = views;
      d.scenes = a.view_scenes;
      d.seed = 900000 + a.seed;
      d.views = 3;
      PlankSceneOptions planks;
      if (!a.textures.empty()) planks.textures_dir = a.textures;
      std::fprintf(stderr, "train: rendering %d plank scenes x 3 views for view pairs into %s\n", d.scenes, views.c_str());
      GeneratePlankDataset(d, planks, PhysicsOptions{});
    }
  }
  PatchPairs data;
  data.size = a.patch.size;
  if (a.view_pairs > 0) {
    ViewPairOptions vo;
    vo.pairs = a.view_pairs;
    vo.seed = a.seed;
    data = ViewPairsFromBop(BopDataset::Open(views), a.patch, vo);
  }
  const std::size_t n_views = data.count();
  if (a.scans > 0) {
    ScanOptions so;
    so.samples = a.scans;
    so.seed = a.seed + 17;
    const PatchPairs scans = ScanPairs(ScanBoards(a), a.patch, so);
    data.inputs.insert(data.inputs.end(), scans.inputs.begin(), scans.inputs.end());
    data.targets.insert(data.targets.end(), scans.targets.begin(), scans.targets.end());
  }
  const double data_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "train: %zu view pairs + %zu scan pairs in %.1f s\n", n_views, data.count() - n_views, data_seconds);
  PatchAutoencoder ae(a.network, a.training.seed);
  if (a.training.checkpoint.empty()) a.training.checkpoint = a.out + ".ckpt";
  const std::string loss_path = a.loss_csv.empty() ? a.out + ".loss.csv" : a.loss_csv;
  const auto on_epoch = [&](const EpochReport& r) {
    if (!a.quiet) {
      const int width = 30, filled = r.epoch * width / r.epochs;
      std::fprintf(stderr, "\r[%s%s] epoch %d/%d loss %.5f val %.5f %.0f samples/s", std::string(filled, '#').c_str(),
                   std::string(width - filled, '.').c_str(), r.epoch, r.epochs, r.train_loss, r.validation_loss,
                   r.samples_per_second);
      if (r.epoch == r.epochs) std::fprintf(stderr, "\n");
      std::fflush(stderr);
    }
  };
  const auto history = ae.Train(data, a.training, a.resume, on_epoch);
  std::ostringstream loss;
  loss << "epoch,train_loss,validation_loss,seconds\n";
  double train_seconds = 0;
  for (const EpochReport& r : history) {
    loss << r.epoch << "," << r.train_loss << "," << r.validation_loss << "," << r.seconds << "\n";
    train_seconds += r.seconds;
  }
  WriteFileStaged(loss_path, loss.str());
  nlohmann::json meta;
  meta["patch"] = OptionsToJson(a.patch);
  meta["training"] = {{"options", OptionsToJson(a.training)}, {"view_pairs", n_views}, {"scan_pairs", data.count() - n_views},
                      {"views_dataset", views}, {"textures", a.textures}, {"boards", a.boards}, {"seed", a.seed},
                      {"data_seconds", data_seconds}, {"train_seconds", train_seconds},
                      {"threads", RequestedThreads()}, {"final_train_loss", history.back().train_loss},
                      {"final_validation_loss", history.back().validation_loss}};
  ae.set_metadata(meta.dump());
  ae.Save(a.out);
  nlohmann::json report = {{"out", a.out}, {"loss_csv", loss_path}, {"checkpoint", a.training.checkpoint},
                           {"samples", data.count()}, {"epochs", history.size()},
                           {"final_train_loss", history.back().train_loss},
                           {"final_validation_loss", history.back().validation_loss},
                           {"train_seconds", train_seconds}, {"encoder_multiply_adds", ae.EncoderMultiplyAdds()}};
  std::cout << report.dump() << std::endl;
}

#ifdef PICKPOSE_HAS_KEYPOINTS_NET
// `pickpose train keypoints`: the keypoint network (docs/keypoints.md) on a BOP dataset with
// rgb, mask_visib and scene_gt, e.g. one `pickpose sim objects --clutter N --split train` wrote.
struct TrainKeypointsArgs {
  std::string dataset, out, resume, loss_csv, models, init, split = "train";
  std::vector<int> obj_ids;
  KeypointNetOptions network;
  KeypointTrainOptions training;
  KeypointDataOptions data;
  bool quiet = false;
};

void RunTrainKeypoints(TrainKeypointsArgs a, const std::string& command_line) {
  Require(a.obj_ids.size() == 1, "train keypoints: one network per object: give exactly one --obj-ids (got ", a.obj_ids.size(), ")");
  RequireValid(a.network, "network options");
  RequireValid(a.training, "training options");
  a.data.split = a.split;
  RequireValid(a.data, "training data options");
  RequireWritableOutput(a.out);  // before hours of training, not after
  SetTorchThreads(RequestedThreads());
  const int obj_id = a.obj_ids[0];
  Require(a.init.empty() || a.resume.empty(), "train keypoints: give --init (start from trained weights) or --resume (continue a checkpoint), not both");
  std::optional<KeypointNetwork> init;
  if (!a.init.empty()) {
    init.emplace(KeypointNetwork::Load(a.init));
    a.network = init->options();  // the architecture is the trained network's
  }
  const auto t0 = std::chrono::steady_clock::now();
  // The keypoints belong to the mesh file of --models (default: the dataset's models/); a
  // simulated dataset's models are re-exports, so pass the originals to ship weights for them.
  char name[32];
  std::snprintf(name, sizeof(name), "obj_%06d.ply", obj_id);
  const std::string mesh_path = (fs::path(a.models.empty() ? a.dataset + "/models" : a.models) / name).string();
  const Mesh mesh = ReadMesh(mesh_path, 0.001);
  const KeypointSet keypoints = MakeKeypointSet(mesh, MeshFileSha256(mesh_path));
  const KeypointTrainingSet set = KeypointTrainingSet::Open(a.dataset, obj_id, keypoints, a.data, a.network.crop_size);
  const double data_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "train keypoints: obj %d, %d images, %d crop samples + %d frame samples per epoch (read in %.1f s)\n",
               obj_id, set.images(), set.crops(), set.frames(), data_seconds);
  KeypointNetwork net(a.network, keypoints, obj_id, a.training.seed);
  if (init) net.InitialiseFrom(*init, "train keypoints --init " + a.init);
  if (a.training.checkpoint.empty()) a.training.checkpoint = a.out + ".ckpt";
  const std::string loss_path = a.loss_csv.empty() ? a.out + ".loss.csv" : a.loss_csv;
  const auto t_train = std::chrono::steady_clock::now();
  const auto on_step = [&](int epoch, int step, int steps) {
    if (a.quiet || (step % 4 != 0 && step != steps)) return;
    const int width = 30, filled = step * width / std::max(steps, 1);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_train).count();
    std::fprintf(stderr, "\r[%s%s] epoch %d/%d step %d/%d %.0f s", std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), epoch, a.training.epochs, step, steps, s);
    std::fflush(stderr);
  };
  std::ofstream loss(loss_path, a.resume.empty() ? std::ios::trunc : std::ios::app);
  if (a.resume.empty()) loss << "epoch,loss,mask_loss,vector_loss,seconds\n";
  const auto on_epoch = [&](const KeypointEpochReport& r) {
    loss << r.epoch << "," << r.loss << "," << r.mask_loss << "," << r.vector_loss << "," << r.seconds << std::endl;
    if (!a.quiet) std::fprintf(stderr, "\repoch %d/%d loss %.4f (mask %.4f, vectors %.4f) %.1f samples/s%30s\n", r.epoch, r.epochs,
                               r.loss, r.mask_loss, r.vector_loss, r.samples_per_second, "");
  };
  const auto history = net.Train(set.Data(), a.training, a.resume, on_epoch, on_step);
  Require(!history.empty(), "train keypoints: no epoch ran");
  loss.close();  // rewritten whole, staged: the resumed run's earlier epochs come from the checkpoint
  std::ostringstream whole;
  whole << "epoch,loss,mask_loss,vector_loss,seconds\n";
  for (const auto& r : history) whole << r.epoch << "," << r.loss << "," << r.mask_loss << "," << r.vector_loss << "," << r.seconds << "\n";
  WriteFileStaged(loss_path, whole.str());
  double train_seconds = 0;
  for (const auto& r : history) train_seconds += r.seconds;
  const double coarse_w = std::ceil(640 * 0.25 / 8) * 8, coarse_h = std::ceil(480 * 0.25 / 8) * 8;
  nlohmann::json meta;
  meta["command"] = command_line;
  meta["training"] = {{"options", OptionsToJson(a.training)}, {"data", OptionsToJson(a.data)}, {"dataset", a.dataset},
                      {"init", a.init.empty() ? nlohmann::json(nullptr) : nlohmann::json(a.init)},
                      {"mesh", mesh_path}, {"images", set.images()}, {"crop_samples", set.crops()},
                      {"frame_samples", set.frames()}, {"epochs_run", history.size()}, {"train_seconds", train_seconds},
                      {"threads", RequestedThreads()}, {"final_loss", history.back().loss},
                      {"final_mask_loss", history.back().mask_loss}, {"final_vector_loss", history.back().vector_loss}};
  net.set_metadata(meta.dump());
  net.Save(a.out);
  nlohmann::json report = {{"out", a.out}, {"loss_csv", loss_path}, {"checkpoint", a.training.checkpoint},
                           {"obj_id", obj_id}, {"mesh_sha256", keypoints.mesh_sha256}, {"epochs", history.size()},
                           {"final_loss", history.back().loss}, {"train_seconds", train_seconds},
                           {"parameters", net.Parameters()}, {"bytes", fs::file_size(a.out)},
                           {"multiply_adds_crop", net.MultiplyAdds(a.network.crop_size, a.network.crop_size)},
                           {"multiply_adds_coarse_640x480", net.MultiplyAdds(static_cast<int>(coarse_w), static_cast<int>(coarse_h))}};
  std::cout << report.dump() << std::endl;
}
#endif

const RegisterCommand kTrain{{
    "train",
    "train networks: `train patches --out WEIGHTS` (the plank paper's patch autoencoder)",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      CLI::App* p = sub.add_subcommand("patches", "the patch autoencoder of LPPPF (plank paper Sec. 2, 5.1, Table 1)");
      auto a = std::make_shared<TrainArgs>();
      p->add_option("--out", a->out, "weights file to write")->required();
      p->add_option("--dataset", a->dataset, "BOP dataset with posed views for view pairs (default: render OUT.views)");
      p->add_option("--textures", a->textures, "folder of board photos for the scans (default: procedural boards)");
      p->add_option("--code-dim", a->network.code_dim, "texture code size")->capture_default_str();
      p->add_option("--width", a->network.width, "channels of the first convolutions (Table 1: 128)")->capture_default_str();
      p->add_option("--epochs", a->training.epochs, "epochs")->capture_default_str();
      p->add_option("--batch", a->training.batch, "mini-batch size")->capture_default_str();
      p->add_option("--lr", a->training.learning_rate, "Adam learning rate")->capture_default_str();
      p->add_option("--seed", a->seed, "seed of the data, the initialisation and the shuffles")->capture_default_str();
      p->add_option("--view-pairs", a->view_pairs, "view-pair samples (paper: 4000, 25 %)")->capture_default_str();
      p->add_option("--scans", a->scans, "board-scan samples (paper: 75 %)")->capture_default_str();
      p->add_option("--boards", a->boards, "boards scanned (paper: 100 board images)")->capture_default_str();
      p->add_option("--view-scenes", a->view_scenes, "scenes rendered for the view pairs when --dataset is not given")->capture_default_str();
      p->add_option("--patch-mode", a->patch.mode, "tangent (metric, oriented) or pixel (raw crop)")->capture_default_str();
      p->add_option("--resume", a->resume, "continue from this checkpoint");
      p->add_option("--checkpoint", a->training.checkpoint, "checkpoint written every epoch (default: OUT.ckpt)");
      p->add_option("--loss-csv", a->loss_csv, "loss per epoch (default: OUT.loss.csv)");
      p->add_flag("--quiet", a->quiet, "no progress bar");
      p->callback([a] {
        a->training.seed = a->seed;
        RunTrainPatches(*a);
      });
#ifdef PICKPOSE_HAS_KEYPOINTS_NET
      CLI::App* k = sub.add_subcommand("keypoints", "the PVNet-style keypoint network of one object (docs/keypoints.md)");
      auto ka = std::make_shared<TrainKeypointsArgs>();
      k->add_option("--dataset", ka->dataset, "BOP dataset with rgb, mask_visib and scene_gt (e.g. from sim objects --clutter)")->required();
      k->add_option("--obj-ids", ka->obj_ids, "the object (one id)")->required()->delimiter(',');
      k->add_option("--out", ka->out, "weights file to write (.pkw)")->required();
      k->add_option("--split", ka->split, "split folder of the dataset")->capture_default_str();
      k->add_option("--models", ka->models, "folder of the mesh the keypoints belong to (default: DATASET/models)");
      k->add_option("--epochs", ka->training.epochs, "epochs")->capture_default_str();
      k->add_option("--batch", ka->training.batch, "mini-batch size")->capture_default_str();
      k->add_option("--lr", ka->training.learning_rate, "Adam learning rate")->capture_default_str();
      k->add_option("--seed", ka->training.seed, "seed of the initialisation, shuffles and augmentation")->capture_default_str();
      k->add_option("--width", ka->network.width, "channels of the first stage")->capture_default_str();
      k->add_option("--blocks", ka->network.residual_blocks, "residual blocks at 1/8")->capture_default_str();
      k->add_option("--crop-size", ka->network.crop_size, "crop side (multiple of 8)")->capture_default_str();
      k->add_option("--frame-fraction", ka->data.frame_fraction, "downscaled-frame samples per crop sample")->capture_default_str();
      k->add_option("--max-images", ka->data.max_images, "read at most this many images (0: all)")->capture_default_str();
      k->add_option("--resume", ka->resume, "continue from this checkpoint");
      k->add_option("--init", ka->init, "start from these trained weights (.pkw, e.g. the shipped ones or another object's): fine-tuning; the architecture is theirs");
      k->add_option("--checkpoint", ka->training.checkpoint, "checkpoint written every epoch (default: OUT.ckpt)");
      k->add_option("--loss-csv", ka->loss_csv, "loss per epoch (default: OUT.loss.csv)");
      k->add_flag("--quiet", ka->quiet, "no progress bar");
      k->callback([ka] {
        RunTrainKeypoints(*ka, "pickpose train keypoints --dataset " + ka->dataset + " --obj-ids " + std::to_string(ka->obj_ids.at(0)) +
                                   " --out " + ka->out + " --epochs " + std::to_string(ka->training.epochs) +
                                   " --seed " + std::to_string(ka->training.seed) + " --width " + std::to_string(ka->network.width) +
                                   (ka->models.empty() ? "" : " --models " + ka->models) +
                                   (ka->init.empty() ? "" : " --init " + ka->init));
      });
#endif
    },
    40}};

}  // namespace
}  // namespace pickpose::app
#endif
