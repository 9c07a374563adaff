// The simulated scene, built from SceneOptions: panels (sim/panel.h) painted with
// seeded textures (sim/textures.h), an Embree scene of them (geometry id = panel index),
// and the baked light (sim/lighting.h). Immutable once built; every query is const and
// thread-safe.
#pragma once

#include <array>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "render/embree_scene.h"
#include "sim/board_print.h"
#include "sim/lighting.h"
#include "sim/panel.h"
#include "sim/scene_options.h"

namespace omnilux {

// A lamp or a window as the truth knows it: the corners of its emitting rectangle.
struct EmitterTruth {
  std::string name;
  std::string kind;  // "lamp" or "window"
  std::array<Eigen::Vector3d, 4> corners;  // counter-clockwise seen from the front
  Eigen::Vector3d normal;                  // the side it shines to
  Eigen::Vector3d radiance;                // of the emitting part (linear RGB)
};

// The calibration board held in the air (sim/calibration_views.h gives its poses): the
// card as a panel facing where the print faces (U along the board's +x, V along its +y,
// so its normal is the board's +z), the light it receives gathered as the table's is.
// The viewport sees it in front of the room; it shadows nothing (it is not part of the
// geometry the light and the other cameras see).
struct HeldBoard {
  BoardPose pose;
  Panel card;
};

class SimScene {
 public:
  // Validates (omnilux::Error kInvalidInput listing every problem), paints, builds and
  // bakes. Takes about a second for the default lab on two cores.
  explicit SimScene(SceneOptions options);

  const SceneOptions& options() const { return options_; }
  const std::vector<Panel>& panels() const { return panels_; }
  const EmbreeScene& geometry() const { return geometry_; }
  const BoardPrint& board() const { return board_; }
  const BakeStats& bake_stats() const { return bake_stats_; }
  const std::vector<EmitterTruth>& emitters() const { return emitters_; }
  const Panel& table_top() const { return panels_[table_top_]; }

  // Radiance arriving along each ray: that of the first surface it meets (front faces;
  // a back face or nothing gives zero). With `board`, the calibration board lies on the
  // table; with `held`, the board held in the air is met too, when it is nearer.
  // `coherent`: the rays are neighbours (a pixel row).
  void trace(std::span<const TraceRay> rays, std::span<Eigen::Vector3f> radiance, bool board,
             bool coherent = true, const HeldBoard* held = nullptr) const;
  Eigen::Vector3f trace(const TraceRay& ray, bool board, const HeldBoard* held = nullptr) const;

  // The radiance a hit sees (as trace does, without a held board).
  Eigen::Vector3f shade(const TraceRay& ray, const RayHit& hit, bool board) const;

  // The board held at `pose`: the card with its light gathered (`seed`: the gather's
  // samples). Takes a fraction of a second.
  HeldBoard hold_board(const BoardPose& pose, std::uint64_t seed) const;

 private:
  SceneOptions options_;
  BoardPrint board_;
  std::vector<Panel> panels_;
  EmbreeScene geometry_;
  BakeStats bake_stats_;
  std::vector<EmitterTruth> emitters_;
  std::size_t table_top_ = 0;
};

}  // namespace omnilux
