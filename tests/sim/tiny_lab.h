// The default lab at 1/8 of its image sizes with a coarse light bake: quick to build,
// for tests that need the lab's geometry and light but not its fine detail.
#pragma once

#include "sim/scene_options.h"

namespace omnilux::testing {

inline SceneOptions tiny_lab() {
  SceneOptions o = scaled_scene(SceneOptions{}, 0.125);
  o.lighting.cell_m = 0.3;
  o.lighting.hemisphere_samples = 4;
  o.lighting.table_hemisphere_samples = 4;
  o.lighting.table_cell_m = 0.1;
  return o;
}

}  // namespace omnilux::testing
