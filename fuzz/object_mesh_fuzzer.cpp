// A virtual object's mesh file (objects[].mesh_file), OBJ or PLY as the first byte picks,
// read as the renderer reads it: load_mesh_file runs assimp in a child process and throws
// omnilux::Error on a file it cannot use, a child that crashed or one that hung among them.
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>

#include "core/error.h"
#include "fuzz_input.h"
#include "render/object_mesh.h"

// The sanitizers' runtime defines it; the replay of a plain build has none.
extern "C" void __sanitizer_set_death_callback(void (*callback)()) __attribute__((weak));

namespace {

// The mesh reader's child is a copy of this process, libFuzzer's crash and time-out
// handlers and the sanitizers' death callback among what it inherits: without this, a
// crash inside assimp that the parent survives as designed would be saved as a finding
// of the harness. The child dies plainly, silently, and the parent's handling is fuzzed.
void die_plainly_in_child() {
  if (__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
  for (const int sig : {SIGSEGV, SIGBUS, SIGABRT, SIGILL, SIGFPE, SIGALRM, SIGINT, SIGTERM, SIGXFSZ, SIGUSR1, SIGUSR2}) {
    std::signal(sig, SIG_DFL);
  }
  if (std::FILE* null = std::freopen("/dev/null", "w", stderr); null == nullptr) ::_exit(1);
}

}  // namespace

// The readers' own files parse in milliseconds; a child still busy after this is hung (the
// parent's handling of that is the same at any timeout), and libFuzzer's -timeout of 10 s
// then holds the parent's wait and the leak check's rerun.
constexpr std::chrono::milliseconds kChildTimeout{2000};

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ::pthread_atfork(nullptr, nullptr, die_plainly_in_child);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size < 1 || size > fuzz::kMaxBinaryBytes) return 0;
  const char* name = data[0] % 2 == 0 ? "mesh.obj" : "mesh.ply";
  try {
    (void)load_mesh_file(fuzz::write_scratch(name, data + 1, size - 1), kChildTimeout);
  } catch (const Error&) {
    // Its documented refusal.
  }
  return 0;
}
