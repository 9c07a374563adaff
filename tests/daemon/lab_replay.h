// The simulated lab as the replay demo runs it, for the daemon's end-to-end tests: the
// recording at half size per side (640 x 480, 512²), a few background frames, and a rig
// that replays it with a coarse dome, so that a build takes seconds.
#pragma once

#include <filesystem>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "bench/bench_rig.h"
#include "config/rig_config.h"
#include "sim/scene_loader.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"

namespace omnilux::testing {

inline constexpr double kLabScale = 0.5;
inline constexpr int kLabDomeFrequency = 8;
inline constexpr int kLabFrames = 4;

struct LabReplay {
  RigConfig config;  // no outputs; the rebuilds are asked for (no light trigger)
  Eigen::Vector3d table_centre = Eigen::Vector3d::Zero();
  Eigen::Vector2d table_centre_pixel = Eigen::Vector2d::Zero();  // as the true viewport sees it
};

// Writes the recording into work/recording; the rig keeps its state in work/state.
inline void write_lab_replay(const std::filesystem::path& work, LabReplay& out) {
  SceneOptions scene = scaled_scene(builtin_lab_scene(), kLabScale);
  scene.frames = kLabFrames;
  const SimRig rig(scene);
  const Result<RecordingManifest> written = write_sim_recording(rig, work / "recording", SimRecordingOptions{});
  ASSERT_TRUE(written.ok()) << written.error().message;
  out.config = bench::replay_rig(scene, work / "recording", work / "state", bench::lab_test_objects());
  out.config.render.dome_frequency = kLabDomeFrequency;
  out.config.map.light_change_threshold = 0;
  out.config.outputs.clear();
  const auto& e = out.config.render.table_extent_m;
  out.table_centre = Eigen::Vector3d((e[0] + e[2]) / 2, (e[1] + e[3]) / 2, 0);
  out.table_centre_pixel = rig.viewport_camera().project(out.table_centre);
}

}  // namespace omnilux::testing
