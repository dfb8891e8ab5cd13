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
#include <string>

#include <nlohmann/json.hpp>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/config.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch_dataset.h"
#include "pickpose/sim/content.h"
#include "pickpose/sim/generator.h"
#include "pickpose/sim/textures.h"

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
  std::ofstream loss;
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
  loss.open(loss_path);
  loss << "epoch,train_loss,validation_loss,seconds\n";
  double train_seconds = 0;
  for (const EpochReport& r : history) {
    loss << r.epoch << "," << r.train_loss << "," << r.validation_loss << "," << r.seconds << "\n";
    train_seconds += r.seconds;
  }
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
    },
    40}};

}  // namespace
}  // namespace pickpose::app
#endif
