// A radiance map's map.json, read with the folder's other files (mesh.ply, fev1.exr)
// valid.
#include "fuzz_input.h"
#include "map_fixture.h"
#include "pipeline/map/radiance_map_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  const std::filesystem::path& dir = fuzz::map_folder();
  fuzz::write_file(dir / "map.json", data, size);
  fuzz::check_failure(load_radiance_map(dir), data, size);
  return 0;
}
