// Scenes whose light changes: [[events]] parse, print back and are checked field by
// field, and scene_states() gives each state of the light as a static scene.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "sim/scene_loader.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const fs::path kScenes = fs::path(OMNILUX_SOURCE_DIR) / "config" / "scenes";

const Rgb kLabLamp = {1000, 980, 930};
const Rgb kOff = {0, 0, 0};

Rgb lamp_radiance(const SceneOptions& scene, const std::string& name) {
  for (const LampOptions& l : scene.lamps) {
    if (l.name == name) return l.radiance;
  }
  ADD_FAILURE() << "no lamp " << name;
  return {};
}

TEST(SceneEvents, ParseAndPrintBackEqual) {
  const SceneLoad load = parse_scene(
      "[[events]]\n"
      "at_s = 25.0\n"
      "target = \"lamp2\"\n"
      "on = false\n"
      "[[events]]\n"
      "at_s = 40.0\n"
      "target = \"window\"\n"
      "scale = 0.5\n"
      "[[events]]\n"
      "at_s = 60.0\n"
      "target = \"lamp3\"\n"
      "radiance = [10.0, 20.0, 30.0]\n",
      "events.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  const std::vector<SceneEvent>& events = load.scene->events;
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].at_s, 25.0);
  EXPECT_FALSE(events[0].at_frame);
  EXPECT_EQ(events[0].target, "lamp2");
  EXPECT_EQ(events[0].on, false);
  EXPECT_FALSE(events[0].radiance || events[0].scale);
  EXPECT_EQ(events[1].scale, 0.5);
  EXPECT_EQ(events[2].radiance, (Rgb{10, 20, 30}));

  const std::string printed = scene_to_toml(*load.scene);
  EXPECT_THAT(printed, HasSubstr("[[events]]\nat_s = 25.0\ntarget = \"lamp2\"\non = false\n"));
  const SceneLoad again = parse_scene(printed, "printed");
  ASSERT_TRUE(again.ok()) << again.report();
  EXPECT_EQ(*again.scene, *load.scene);
}

TEST(SceneEvents, AtFrameParses) {
  const SceneLoad load = parse_scene("[[events]]\nat_frame = 12\ntarget = \"lamp1\"\non = false\n", "frame.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  EXPECT_EQ(load.scene->events[0].at_frame, 12);
  EXPECT_FALSE(load.scene->events[0].at_s);
}

struct BadEvent {
  std::string name;
  std::string events;    // [[events]] tables
  std::string expected;  // a part of the report
};

TEST(SceneEvents, EachProblemIsOneLineNamingTheField) {
  const std::vector<BadEvent> bad = {
      {"both times", "at_s = 1.0\nat_frame = 3\ntarget = \"lamp1\"\non = false\n",
       "events[0].at_frame: give exactly one of at_s (seconds) and at_frame (viewport frames)"},
      {"no time", "target = \"lamp1\"\non = false\n",
       "events[0].at_s: give exactly one of at_s (seconds) and at_frame (viewport frames)"},
      {"at the start", "at_s = 0.0\ntarget = \"lamp1\"\non = false\n",
       "events[0].at_s: must be a finite time after the start (> 0 s) of at most 1e7 s"},
      {"past the longest timeline", "at_s = 1e300\ntarget = \"lamp1\"\non = false\n",
       "events[0].at_s: must be a finite time after the start (> 0 s) of at most 1e7 s"},
      {"at the first frame", "at_frame = 0\ntarget = \"lamp1\"\non = false\n",
       "events[0].at_frame: must be a viewport frame after the first (> 0)"},
      {"no target", "at_s = 1.0\non = false\n", "events[0].target: required key is missing"},
      {"an unknown target", "at_s = 1.0\ntarget = \"lamp9\"\non = false\n",
       "events[0].target: no lamp or window named 'lamp9'"},
      {"an object as target", "at_s = 1.0\ntarget = \"book\"\non = false\n",
       "events[0].target: no lamp or window named 'book'"},
      {"no change", "at_s = 1.0\ntarget = \"lamp1\"\n", "events[0].radiance: give exactly one of radiance, scale and on"},
      {"two changes", "at_s = 1.0\ntarget = \"lamp1\"\nscale = 2.0\nradiance = [1.0, 1.0, 1.0]\n",
       "events[0].scale: give exactly one of radiance, scale and on"},
      {"a negative radiance", "at_s = 1.0\ntarget = \"lamp1\"\nradiance = [1.0, -1.0, 1.0]\n",
       "events[0].radiance[1]: must be in [0, 1e+09] radiance units, is -1"},
      {"a negative scale", "at_s = 1.0\ntarget = \"lamp1\"\nscale = -0.5\n",
       "events[0].scale: must be in [0, 1e+09], is -0.5"},
      {"a scale past the radiance bound", "at_s = 1.0\ntarget = \"lamp1\"\nscale = 1e300\n",
       "events[0].scale: must be in [0, 1e+09], is 1e+300"},
      {"an infinite scale", "at_s = 1.0\ntarget = \"lamp1\"\nscale = inf\n",
       "events[0].scale: must be a finite number, is inf"},
      {"two clocks", "at_s = 1.0\ntarget = \"lamp1\"\non = false\n[[events]]\nat_frame = 4\ntarget = \"lamp2\"\non = false\n",
       "events[1].at_frame: the events of a scene all use one clock, and events[0] uses at_s"},
      {"an unknown key", "at = 1.0\ntarget = \"lamp1\"\non = false\n", "events[0].at: unknown key"},
      {"a wrong type", "at_s = 1.0\ntarget = \"lamp1\"\non = 1\n", "events[0].on: must be"},
  };
  for (const BadEvent& b : bad) {
    SCOPED_TRACE(b.name);
    const SceneLoad load = parse_scene("[[events]]\n" + b.events, "bad.toml");
    ASSERT_FALSE(load.ok());
    const std::string report = load.report();
    EXPECT_THAT(report, HasSubstr("bad.toml:"));
    EXPECT_THAT(report, HasSubstr(b.expected));
    EXPECT_EQ(report.find('\n'), report.size() - 1) << report;  // one problem, one line
  }
}

TEST(SceneEvents, StatesApplyEachTimesChangesInOrder) {
  SceneOptions scene;
  // Two times: lamp2 and lamp5 off at 25 s (one change), then lamp2 back on at a tenth
  // of its light, lamp5 back to its own, and the window halved at 40 s. Listed out of
  // time order.
  scene.events = {{.at_s = 40.0, .target = "lamp2", .on = true},
                  {.at_s = 25.0, .target = "lamp2", .on = false},
                  {.at_s = 25.0, .target = "lamp5", .on = false},
                  {.at_s = 40.0, .target = "lamp2", .scale = 0.1},
                  {.at_s = 40.0, .target = "lamp5", .radiance = Rgb{500, 500, 500}},
                  {.at_s = 40.0, .target = "window", .scale = 0.5}};
  ASSERT_TRUE(scene.validate().empty());
  const std::vector<SceneState> states = scene_states(scene);
  ASSERT_EQ(states.size(), 3u);

  EXPECT_EQ(states[0].index, 0);
  EXPECT_FALSE(states[0].at_s || states[0].at_frame);
  SceneOptions as_written = scene;
  as_written.events.clear();
  EXPECT_EQ(states[0].scene, as_written);

  EXPECT_EQ(states[1].index, 1);
  EXPECT_EQ(states[1].at_s, 25.0);
  EXPECT_EQ(lamp_radiance(states[1].scene, "lamp2"), kOff);
  EXPECT_EQ(lamp_radiance(states[1].scene, "lamp5"), kOff);
  EXPECT_EQ(lamp_radiance(states[1].scene, "lamp1"), kLabLamp);
  EXPECT_TRUE(states[1].scene.events.empty());

  EXPECT_EQ(states[2].at_s, 40.0);
  // On again is the scene's own radiance, then a tenth of it: in the order listed.
  const Rgb lamp2 = lamp_radiance(states[2].scene, "lamp2");
  for (int c = 0; c < 3; ++c) EXPECT_DOUBLE_EQ(lamp2[c], 0.1 * kLabLamp[c]);
  EXPECT_EQ(lamp_radiance(states[2].scene, "lamp5"), (Rgb{500, 500, 500}));
  const Rgb window = SceneOptions{}.windows[0].radiance;
  for (int c = 0; c < 3; ++c) EXPECT_DOUBLE_EQ(states[2].scene.windows[0].radiance[c], 0.5 * window[c]);
  EXPECT_TRUE(states[2].scene.validate().empty());
}

TEST(SceneEvents, AStaticSceneHasOneState) {
  const std::vector<SceneState> states = scene_states(SceneOptions{});
  ASSERT_EQ(states.size(), 1u);
  EXPECT_EQ(states[0].scene, SceneOptions{});
}

TEST(SceneEvents, TheLightsGoOffInTheLabAndTheDaylightDims) {
  Result<SceneOptions> lab = load_scene(kScenes / "lab_lights_off.toml");
  ASSERT_TRUE(lab) << lab.error().message;
  const std::vector<SceneState> lab_states = scene_states(*lab);
  ASSERT_EQ(lab_states.size(), 2u);
  // Its first state is the lab itself.
  SceneOptions first = lab_states[0].scene;
  first.name = SceneOptions{}.name;
  first.description = SceneOptions{}.description;
  EXPECT_EQ(first, SceneOptions{});
  EXPECT_EQ(lab_states[1].at_s, 25.0);
  for (const LampOptions& l : lab_states[1].scene.lamps) {
    EXPECT_EQ(l.radiance, l.name == "lamp2" || l.name == "lamp5" ? kOff : kLabLamp) << l.name;
  }

  Result<SceneOptions> day = load_scene(kScenes / "daylight_dims.toml");
  ASSERT_TRUE(day) << day.error().message;
  const std::vector<SceneState> day_states = scene_states(*day);
  ASSERT_EQ(day_states.size(), 2u);
  EXPECT_EQ(day_states[1].at_s, 25.0);
  ASSERT_EQ(day_states[1].scene.windows.size(), 1u);
  for (int c = 0; c < 3; ++c) {
    EXPECT_DOUBLE_EQ(day_states[1].scene.windows[0].radiance[c], 0.5 * day_states[0].scene.windows[0].radiance[c]);
  }
}

}  // namespace
}  // namespace omnilux
