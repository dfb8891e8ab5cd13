// pickpose/pipeline/dataset_detection.h: every image of a BOP dataset through ObjectDetectors,
// as `pickpose detect --dataset` and `pickpose bench planks` run it.
//
//   ObjectDetectors set(dataset.models(), {}, config, cache_dir);
//   DatasetDetection run = DetectDataset(set, dataset, {});
//   WriteResultsCsv("results.csv", run.estimates);
//
// Ground truth is never read. Each image's `time` (../shared/CONVENTIONS.md) is the wall time of
// ObjectDetectors::Detect plus the cross-object interpretation: databases loaded, the frame read.
#pragma once

#include <functional>
#include <optional>
#include <vector>

#include "pickpose/geometry/cloud.h"
#include "pickpose/io/bop.h"
#include "pickpose/pipeline/object_detectors.h"

namespace pickpose {

struct DatasetDetectionOptions {
  std::optional<PixelRoi> roi;  // only these pixels are searched (depth outside is cleared)
  bool each_alone = false;      // no cross-object interpretation (ppf/interpretation.h)
};

struct DatasetDetection {
  std::vector<PoseEstimate> estimates;  // every image's rows, `time` filled in
  int images = 0;                       // images detected
  int skipped_without_depth = 0;        // images without a depth file (the methods need depth)
  int dropped_shared = 0;               // detections the interpretation dropped
  double total_seconds = 0;             // sum of the images' times
  ObjectDetectStats stages;             // every object's stages, summed over the images
  double MeanSeconds() const { return images > 0 ? total_seconds / images : 0.0; }
  // `stages` with every time divided by the images (the counts stay totals); zeros without images.
  ObjectDetectStats MeanStages() const;
};

// Called after each image with (images done, images in total).
using DatasetProgress = std::function<void(int done, int total)>;

// test_targets_bop19.json, when the dataset has it, names the objects of each image and their
// instance counts: only those are detected, and at most inst_count estimates per object are
// kept, as the BOP 6D-localisation task scores them. Throws Error for unreadable images.
DatasetDetection DetectDataset(const ObjectDetectors& set, const BopDataset& dataset,
                               const DatasetDetectionOptions& options, const DatasetProgress& progress = {});

}  // namespace pickpose
