// An [[outputs]] kind = "files": every Nth composite written to a folder as PNG (8-bit,
// as shown) or EXR (linear, through the viewport's response), and any composite on
// request (POST /save). Files are named composite_<index>.png|exr after the composite's
// index and appear atomically (written aside, then renamed).
//
// consume() runs on the compositor thread and never waits: it hands the composite to
// the output's writer thread, replacing one still waiting (counted as skipped).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "config/rig_config.h"
#include "core/result.h"
#include "runtime/error_log.h"
#include "runtime/live_compositor.h"

namespace omnilux {

struct FilesOutputStatus {
  std::string dir;
  std::uint64_t written = 0;
  std::uint64_t skipped = 0;  // due while the writer was still busy
  std::uint64_t failed = 0;
  std::string last_file;
};

// Says which files output of `config` (read from `config_file`) names a path that cannot
// be its folder (kInvalidInput: "rig.toml: outputs[1].dir: /srv/out exists and is not a
// folder"), changing nothing: what check-config runs.
Status check_files_outputs(const RigConfig& config, const std::filesystem::path& config_file);

// check_files_outputs(), then creates every folder, or says which one cannot be. The
// daemon calls it before it starts or reloads, so a bad folder is refused, not logged
// per frame.
Status prepare_files_outputs(const RigConfig& config, const std::filesystem::path& config_file);

class FilesOutput final : public CompositeSink {
 public:
  // `dir` is the output's folder, resolved against the config file.
  FilesOutput(OutputOptions options, std::filesystem::path dir, ErrorLog& errors);
  ~FilesOutput() override;  // finish(nullptr)

  void consume(const std::shared_ptr<const Composite>& composite) override;

  // Any thread: writes `composite` now and returns the file.
  Result<std::string> write(const Composite& composite);

  // Writes what is pending, then `last` unless it was written already, and stops the
  // writer thread. Later consume() calls do nothing.
  void finish(const std::shared_ptr<const Composite>& last);

  const OutputOptions& options() const { return options_; }
  FilesOutputStatus status() const;

 private:
  void run(const std::stop_token& stop);
  std::filesystem::path file_for(const Composite& composite) const;

  const OutputOptions options_;
  const std::filesystem::path dir_;
  ErrorLog& errors_;

  mutable std::mutex mutex_;
  std::condition_variable_any wake_;
  std::shared_ptr<const Composite> pending_;
  std::uint64_t seen_ = 0;
  std::uint64_t last_written_index_ = 0;
  bool finished_ = false;
  FilesOutputStatus status_;

  std::jthread writer_;
};

// The linear image of an 8-bit BGR composite: through `lut` (256 entries) when given,
// else the sRGB decoding curve. CV_32FC3.
cv::Mat linearize_bgr8(const cv::Mat& bgr8, const std::vector<float>* lut);

}  // namespace omnilux
