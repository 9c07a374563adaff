// A rig config file, read as `omnilux check-config` reads it; a config that loads must
// print as TOML that loads back equal (to_toml's promise).
#include <cstdlib>

#include "config/loader.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  const ConfigLoad load = load_config_file(fuzz::write_scratch("rig.toml", data, size));
  if (!load.ok()) {
    (void)load.report();
    return 0;
  }
  const ConfigLoad again = parse_config(to_toml(*load.config), "rig.toml");
  if (!again.ok() || !(*again.config == *load.config)) {
    std::fprintf(stderr, "to_toml does not load back equal:\n%s\n", again.report().c_str());
    std::abort();
  }
  return 0;
}
