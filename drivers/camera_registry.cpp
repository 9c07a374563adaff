#include "drivers/camera_registry.h"

#include <map>
#include <mutex>

#include "drivers/builtin_backends.h"

namespace omnilux {
namespace {

struct Registry {
  Registry() {
    for (const BuiltinBackend& b : builtin_backends()) {
      if (b.built) factories[b.kind] = b.make;
    }
  }
  std::mutex mutex;
  std::map<DriverKind, CameraFactory> factories;
};

Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

CameraFactory register_backend(DriverKind kind, CameraFactory factory) {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  CameraFactory previous;
  auto it = r.factories.find(kind);
  if (it != r.factories.end()) previous = std::move(it->second);
  if (factory) r.factories[kind] = std::move(factory);
  else r.factories.erase(kind);
  return previous;
}

std::vector<DriverKind> registered_backends() {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  std::vector<DriverKind> kinds;
  for (const auto& [kind, factory] : r.factories) kinds.push_back(kind);
  return kinds;
}

Result<std::unique_ptr<Camera>> make_camera(const CameraOptions& options) {
  const Problems problems = options.validate();
  if (!problems.empty()) {
    std::string message = "camera '" + options.name + "':";
    for (const Problem& p : problems) message += " " + p.field + ": " + p.message + ";";
    message.pop_back();
    return fail(ErrorCode::kInvalidArgument, message);
  }
  CameraFactory factory;
  {
    Registry& r = registry();
    std::lock_guard lock(r.mutex);
    auto it = r.factories.find(options.driver);
    if (it != r.factories.end()) factory = it->second;
  }
  if (!factory) {
    return fail(ErrorCode::kUnsupported, "camera '" + options.name + "': the '" +
                                             std::string(driver_kind_name(options.driver)) +
                                             "' backend is not built into this omnilux");
  }
  return factory(options);
}

}  // namespace omnilux
