// The default lab at a fraction of its image sizes (the field of view stays) with a
// coarse light bake: quick to build, for tests that need the lab's geometry and light
// but not its fine detail.
#pragma once

#include "sim/scene_options.h"

namespace omnilux::testing {

inline SceneOptions coarse_lab(double scale) {
  SceneOptions o = scaled_scene(SceneOptions{}, scale);
  o.lighting.cell_m = 0.3;
  o.lighting.hemisphere_samples = 4;
  o.lighting.table_hemisphere_samples = 4;
  o.lighting.table_cell_m = 0.1;
  return o;
}

// 1/8 of the image sizes.
inline SceneOptions tiny_lab() { return coarse_lab(0.125); }

}  // namespace omnilux::testing
