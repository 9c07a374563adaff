// A recording's manifest.json, opened as the replay driver opens a recording (the files
// it lists are not there: the manifest's own checks come first); a manifest that opens
// must survive its JSON form unchanged.
#include <cstdlib>

#include "drivers/recording.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  const std::filesystem::path dir = fuzz::scratch_dir() / "recording";
  fuzz::write_scratch("recording/manifest.json", data, size);
  Result<Recording> recording = Recording::open(dir);
  fuzz::check_failure(recording, data, size);
  if (!recording.ok()) return 0;
  Result<RecordingManifest> again = manifest_from_json(manifest_to_json(recording->manifest()));
  if (!again.ok() || !(*again == recording->manifest())) {
    std::fprintf(stderr, "manifest_to_json does not read back equal\n");
    std::abort();
  }
  return 0;
}
