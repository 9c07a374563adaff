#include "runtime/files_output.h"

#include <cstdio>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/atomic_file.h"
#include "core/exr_io.h"
#include "core/log.h"
#include "runtime/light_meter.h"

namespace omnilux {
namespace fs = std::filesystem;

cv::Mat linearize_bgr8(const cv::Mat& bgr8, const std::vector<float>* lut) {
  cv::Mat table(1, 256, CV_32F);
  for (int i = 0; i < 256; ++i) {
    table.at<float>(i) = lut && lut->size() == 256 ? (*lut)[static_cast<std::size_t>(i)]
                                                   : static_cast<float>(srgb_to_linear(i / 255.0));
  }
  cv::Mat out;
  cv::LUT(bgr8, table, out);  // 8-bit in, float out: one table for all three channels
  return out;
}

namespace {

// "rig.toml: outputs[1].dir: /srv/out", the name of output `i` in a reason.
std::string output_field(const fs::path& config_file, std::size_t i, const OutputOptions& o) {
  const std::string source = config_file.empty() ? "" : config_file.string() + ": ";
  return source + "outputs[" + std::to_string(i) + "].dir: " + o.dir;
}

}  // namespace

Status check_files_outputs(const RigConfig& config, const fs::path& config_file) {
  for (std::size_t i = 0; i < config.outputs.size(); ++i) {
    const OutputOptions& o = config.outputs[i];
    if (o.kind != OutputKind::kFiles) continue;
    std::error_code ec;
    if (fs::exists(o.dir, ec) && !fs::is_directory(o.dir, ec)) {
      return fail(ErrorCode::kInvalidInput, output_field(config_file, i, o) + " exists and is not a folder");
    }
  }
  return {};
}

Status prepare_files_outputs(const RigConfig& config, const fs::path& config_file) {
  if (Status s = check_files_outputs(config, config_file); !s) return s;
  for (std::size_t i = 0; i < config.outputs.size(); ++i) {
    const OutputOptions& o = config.outputs[i];
    if (o.kind != OutputKind::kFiles) continue;
    std::error_code ec;
    fs::create_directories(o.dir, ec);
    if (ec) {
      return fail(ErrorCode::kInvalidInput, output_field(config_file, i, o) + ": cannot create the folder: " + ec.message());
    }
  }
  return {};
}

FilesOutput::FilesOutput(OutputOptions options, fs::path dir, ErrorLog& errors)
    : options_(std::move(options)), dir_(std::move(dir)), errors_(errors) {
  status_.dir = dir_.string();
  writer_ = std::jthread([this](std::stop_token stop) { run(stop); });
}

FilesOutput::~FilesOutput() { finish(nullptr); }

fs::path FilesOutput::file_for(const Composite& composite) const {
  char name[64];
  std::snprintf(name, sizeof(name), "composite_%06llu.%s", static_cast<unsigned long long>(composite.index),
                options_.format == ImageFileFormat::kExr ? "exr" : "png");
  return dir_ / name;
}

void FilesOutput::consume(const std::shared_ptr<const Composite>& composite) {
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    // The first composite, then every Nth: a short run still leaves a file.
    if (seen_++ % static_cast<std::uint64_t>(std::max(options_.every_n, 1)) != 0) return;
    if (pending_) ++status_.skipped;
    pending_ = composite;
  }
  wake_.notify_one();
}

Result<std::string> FilesOutput::write(const Composite& composite) {
  const fs::path file = file_for(composite);
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) return fail(ErrorCode::kIo, dir_.string() + ": cannot create: " + ec.message());
  Status written;
  if (options_.format == ImageFileFormat::kExr) {
    ExrImage image;
    image.bgr = linearize_bgr8(composite.image, composite.linear_lut.get());
    written = write_exr(file, image, ExrPixelType::kHalf);
  } else {
    std::vector<uchar> png;
    if (!cv::imencode(".png", composite.image, png)) {
      written = fail(ErrorCode::kIo, file.string() + ": PNG encoding failed");
    } else {
      written = write_file_atomically(file, std::span<const unsigned char>(png.data(), png.size()));
    }
  }
  std::lock_guard lock(mutex_);
  if (!written) {
    ++status_.failed;
    return written.error();
  }
  ++status_.written;
  status_.last_file = file.string();
  last_written_index_ = std::max(last_written_index_, composite.index);
  return file.string();
}

void FilesOutput::run(const std::stop_token& stop) {
  for (;;) {
    std::shared_ptr<const Composite> next;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, stop, [&] { return pending_ != nullptr; });
      if (!pending_) return;  // stopped with nothing left
      next = std::move(pending_);
    }
    Result<std::string> r = write(*next);
    if (!r) errors_.report("output files " + dir_.string(), r.error().message);
  }
}

void FilesOutput::finish(const std::shared_ptr<const Composite>& last) {
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    finished_ = true;
  }
  if (writer_.joinable()) {
    writer_.request_stop();
    writer_.join();
  }
  std::shared_ptr<const Composite> pending;
  {
    std::lock_guard lock(mutex_);
    pending = std::move(pending_);
  }
  if (pending) {
    if (auto r = write(*pending); !r) errors_.report("output files " + dir_.string(), r.error().message);
  }
  bool written_already = false;
  {
    std::lock_guard lock(mutex_);
    written_already = last && last->index <= last_written_index_;
  }
  if (last && !written_already) {
    if (auto r = write(*last); !r) {
      errors_.report("output files " + dir_.string(), r.error().message);
    } else {
      module_logger("daemon")->info("last composite written to {}", *r);
    }
  }
}

FilesOutputStatus FilesOutput::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

}  // namespace omnilux
