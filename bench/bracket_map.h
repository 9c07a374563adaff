// The radiance map the pipeline builds from two fisheye brackets, for benchmarks on the
// simulated rig: the response recovered from C1's bracket (Debevec & Malik, as
// omnilux map --response recover does), both brackets merged with it, the map builder
// with the paper's lens falloff.
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/map_options.h"
#include "pipeline/map/radiance_map.h"

namespace omnilux::bench {

// Merges a fisheye's brackets as the daemon does: the response recovered once (from the
// bracket given here), then one merger for every bracket of that camera.
class BracketMerger {
 public:
  explicit BracketMerger(const std::vector<BracketFrame>& bracket);
  ~BracketMerger();

  struct Merged {
    cv::Mat radiance;  // CV_32FC3, B, G, R
    cv::Mat flags;     // CV_8UC1, HdrFlag bits
  };
  Merged merge(const std::vector<BracketFrame>& bracket) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

RadianceMap map_from_brackets(const std::vector<BracketFrame>& c1, const FisheyeCamera& camera1,
                              const std::vector<BracketFrame>& c2, const FisheyeCamera& camera2,
                              const MapOptions& options);

}  // namespace omnilux::bench
