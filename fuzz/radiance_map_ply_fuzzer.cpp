// A radiance map's mesh.ply, read with the folder's other files (map.json, fev1.exr)
// valid.
#include "fuzz_input.h"
#include "map_fixture.h"
#include "pipeline/map/radiance_map_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxBinaryBytes) return 0;
  const std::filesystem::path& dir = fuzz::map_folder();
  fuzz::write_file(dir / "mesh.ply", data, size);
  fuzz::check_failure(load_radiance_map(dir), data, size);
  return 0;
}
