// A virtual object's mesh file (objects[].mesh_file), OBJ or PLY as the first byte picks,
// read with assimp as the renderer reads it; load_mesh_file throws omnilux::Error on a
// file it cannot use.
#include "core/error.h"
#include "fuzz_input.h"
#include "render/object_mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size < 1 || size > fuzz::kMaxBinaryBytes) return 0;
  const char* name = data[0] % 2 == 0 ? "mesh.obj" : "mesh.ply";
  try {
    (void)load_mesh_file(fuzz::write_scratch(name, data + 1, size - 1));
  } catch (const Error&) {
    // Its documented refusal.
  }
  return 0;
}
