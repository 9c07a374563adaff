// A scene file of the simulator; a scene that loads must print as TOML that loads back
// equal (scene_to_toml's promise).
#include <cstdlib>

#include "fuzz_input.h"
#include "sim/scene_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  const SceneLoad load = load_scene_file(fuzz::write_scratch("scene.toml", data, size));
  if (!load.ok()) {
    (void)load.report();
    return 0;
  }
  const SceneLoad again = parse_scene(scene_to_toml(*load.scene), "scene.toml");
  if (!again.ok() || !(*again.scene == *load.scene)) {
    std::fprintf(stderr, "scene_to_toml does not load back equal:\n%s\n", again.report().c_str());
    std::abort();
  }
  return 0;
}
