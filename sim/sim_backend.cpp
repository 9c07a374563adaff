#include "sim/sim_backend.h"

#include "drivers/camera_registry.h"
#include "sim/scene_loader.h"
#include "sim/sim_camera.h"

namespace omnilux {

void register_sim_backend() {
  register_backend(DriverKind::kSim, [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> {
    if (options.device.empty()) return make_sim_camera(options, builtin_lab_scene(), kBuiltinLabSceneName);
    Result<SceneOptions> scene = load_scene(options.device);
    if (!scene) return fail(scene.error().code, "camera '" + options.name + "': " + scene.error().message);
    return make_sim_camera(options, *scene, options.device);
  });
}

}  // namespace omnilux
