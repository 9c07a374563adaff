#include "pipeline/hdr/response_curve.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/json_file.h"

namespace omnilux {
namespace {

constexpr const char* kFormat = "omnilux-response";
constexpr int kVersion = 1;

const std::vector<std::string>& channel_names(int channels) {
  static const std::vector<std::string> colour = {"B", "G", "R"};
  static const std::vector<std::string> mono = {"Y"};
  return channels == 3 ? colour : mono;
}

}  // namespace

SensorLevels resolve_levels(const HdrOptions& options, int container_bits) {
  SensorLevels levels;
  levels.bit_depth = options.bit_depth != 0 ? options.bit_depth : container_bits;
  if (levels.bit_depth > container_bits) {
    throw Error(ErrorCode::kInvalidInput, "bit_depth " + std::to_string(levels.bit_depth) + " does not fit " +
                                              std::to_string(container_bits) + "-bit images");
  }
  levels.black_level = options.black_level;
  levels.saturation_level = options.saturation_level > 0 ? options.saturation_level : levels.max_value();
  if (levels.saturation_level > levels.max_value()) {
    throw Error(ErrorCode::kInvalidInput, "saturation_level " + std::to_string(levels.saturation_level) +
                                              " exceeds the largest " + std::to_string(levels.bit_depth) +
                                              "-bit value " + std::to_string(levels.max_value()));
  }
  if (!(levels.black_level < levels.saturation_level)) {
    throw Error(ErrorCode::kInvalidInput, "black_level must be below saturation_level");
  }
  return levels;
}

ResponseCurve ResponseCurve::linear(const SensorLevels& levels, int channels) {
  if (channels != 1 && channels != 3) throw Error(ErrorCode::kInvalidArgument, "a curve has 1 or 3 channels");
  if (!(levels.black_level < levels.saturation_level)) {
    throw Error(ErrorCode::kInvalidArgument, "black_level must be below saturation_level");
  }
  ResponseCurve c;
  c.model_ = Model::kLinear;
  c.levels_ = levels;
  c.channels_ = channels;
  return c;
}

ResponseCurve ResponseCurve::recovered(const SensorLevels& levels, std::vector<std::vector<double>> log_exposure) {
  const std::size_t channels = log_exposure.size();
  if (channels != 1 && channels != 3) throw Error(ErrorCode::kInvalidArgument, "a curve has 1 or 3 channels");
  const std::size_t knots = log_exposure[0].size();
  if (knots < 2 || knots > static_cast<std::size_t>(levels.max_value()) + 1) {
    throw Error(ErrorCode::kInvalidArgument, "a recovered curve needs 2 to 2^bit_depth knots");
  }
  for (const auto& g : log_exposure) {
    if (g.size() != knots) throw Error(ErrorCode::kInvalidArgument, "every channel needs the same number of knots");
    for (double v : g) {
      if (!std::isfinite(v)) throw Error(ErrorCode::kInvalidArgument, "log exposures must be finite");
    }
  }
  if (!(levels.black_level < levels.saturation_level)) {
    throw Error(ErrorCode::kInvalidArgument, "black_level must be below saturation_level");
  }
  ResponseCurve c;
  c.model_ = Model::kRecovered;
  c.levels_ = levels;
  c.channels_ = static_cast<int>(channels);
  c.log_exposure_ = std::move(log_exposure);
  return c;
}

ResponseCurve ResponseCurve::srgb(const SensorLevels& levels, int channels) {
  constexpr int kMaxKnots = 4096;
  const int knots = std::min(levels.max_value() + 1, kMaxKnots);
  const double span = levels.saturation_level - levels.black_level;
  if (!(span > 0)) throw Error(ErrorCode::kInvalidArgument, "black_level must be below saturation_level");
  const auto log_decoded = [&](double z) {
    // Half a DN above black at the least: the log stays finite where nothing is measured.
    const double v = std::clamp((z - levels.black_level) / span, 0.5 / span, 1.0);
    return std::log(v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4));
  };
  // X = 1 at mid-range, as every curve is anchored.
  const double g_mid = log_decoded(levels.mid());
  std::vector<double> g(static_cast<std::size_t>(knots));
  for (int k = 0; k < knots; ++k) g[static_cast<std::size_t>(k)] = log_decoded(double(k) * levels.max_value() / (knots - 1)) - g_mid;
  return recovered(levels, std::vector<std::vector<double>>(static_cast<std::size_t>(channels), g));
}

int ResponseCurve::knots() const {
  return log_exposure_.empty() ? 0 : static_cast<int>(log_exposure_[0].size());
}

double ResponseCurve::knot_value(int k) const {
  return double(k) * levels_.max_value() / (knots() - 1);
}

double ResponseCurve::exposure(int channel, double z) const {
  z = std::clamp(z, levels_.black_level, levels_.saturation_level);
  if (model_ == Model::kLinear) return (z - levels_.black_level) / (levels_.mid() - levels_.black_level);
  const std::vector<double>& g = log_exposure_[channel];
  const double u = z * (knots() - 1) / levels_.max_value();
  const int k = std::min(static_cast<int>(u), knots() - 2);
  const double t = u - k;
  return std::exp((1 - t) * g[k] + t * g[k + 1]);
}

std::string response_to_json(const ResponseCurve& curve) {
  nlohmann::ordered_json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["model"] = curve.model() == ResponseCurve::Model::kLinear ? "linear" : "recovered";
  j["bit_depth"] = curve.levels().bit_depth;
  j["black_level"] = curve.levels().black_level;
  j["saturation_level"] = curve.levels().saturation_level;
  j["channels"] = channel_names(curve.channels());
  std::string text = j.dump(1);
  if (curve.model() == ResponseCurve::Model::kRecovered) {
    // One line per channel keeps the file small and readable.
    text.erase(text.size() - 2);  // "\n}"
    text += ",\n \"log_exposure\": [";
    for (int c = 0; c < curve.channels(); ++c) {
      text += (c == 0 ? "\n  " : ",\n  ") + nlohmann::json(curve.log_exposure()[c]).dump();
    }
    text += "\n ]\n}";
  }
  return text + "\n";
}

Result<ResponseCurve> response_from_json(const std::string& text, const std::string& source) {
  const std::string where = source + ": ";
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    return fail(ErrorCode::kInvalidInput, where + "not JSON: a syntax error at byte " + std::to_string(e.byte));
  } catch (const nlohmann::json::exception&) {
    return fail(ErrorCode::kInvalidInput, where + "not JSON: a number out of range");
  }
  auto bad = [&](const std::string& field, const std::string& what) {
    return fail(ErrorCode::kInvalidInput, where + field + ": " + what);
  };
  if (!j.is_object()) return bad("(root)", "must be an object");
  if (!j.contains("format") || j["format"] != kFormat) return bad("format", std::string("must be \"") + kFormat + "\"");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"] != kVersion) {
    return bad("version", "must be " + std::to_string(kVersion));
  }
  try {
    SensorLevels levels;
    constexpr int kMinBits = 8, kMaxBits = 16;  // the containers frames come in
    levels.bit_depth =
        static_cast<int>(json_integer(json_required(j, "", "bit_depth"), "bit_depth", kMinBits, kMaxBits));
    levels.black_level = json_number(json_required(j, "", "black_level"), "black_level");
    levels.saturation_level = json_number(json_required(j, "", "saturation_level"), "saturation_level");
    if (!(levels.black_level >= 0 && levels.black_level < levels.saturation_level &&
          levels.saturation_level <= levels.max_value())) {
      return bad("saturation_level", "levels must satisfy 0 <= black_level < saturation_level <= 2^bit_depth - 1");
    }
    const nlohmann::json& channel_list = json_required(j, "", "channels");
    std::vector<std::string> names;
    if (channel_list.is_array()) {
      for (std::size_t c = 0; c < channel_list.size(); ++c) {
        names.push_back(json_string(channel_list[c], json_index("channels", c)));
      }
    }
    if (names != channel_names(1) && names != channel_names(3)) {
      return bad("channels", "must be [\"B\", \"G\", \"R\"] or [\"Y\"]");
    }
    const int channels = static_cast<int>(names.size());
    const std::string model = json_string(json_required(j, "", "model"), "model");
    if (model == "linear") return ResponseCurve::linear(levels, channels);
    if (model != "recovered") return bad("model", "must be \"linear\" or \"recovered\"");
    const nlohmann::json& tables = json_required(j, "", "log_exposure");
    if (!tables.is_array()) return bad("log_exposure", "must be an array of tables");
    std::vector<std::vector<double>> table;
    // exp(g) is the exposure: beyond this it is no longer a finite double.
    constexpr double kMaxLogExposure = 700;
    for (std::size_t c = 0; c < tables.size(); ++c) {
      table.push_back(json_numbers(tables[c], json_index("log_exposure", c)));
      for (double g : table.back()) {
        if (std::abs(g) > kMaxLogExposure) {
          return bad(json_index("log_exposure", c), "values must lie within -700 and 700 (the log of an exposure)");
        }
      }
    }
    if (static_cast<int>(table.size()) != channels) return bad("log_exposure", "needs one table per channel");
    for (const auto& g : table) {
      if (g.size() < 2 || g.size() != table[0].size() || g.size() > std::size_t(levels.max_value()) + 1) {
        return bad("log_exposure", "tables must have the same length, 2 to 2^bit_depth knots");
      }
      for (std::size_t k = 1; k < g.size(); ++k) {
        if (g[k] < g[k - 1]) return bad("log_exposure", "must be non-decreasing (knot " + std::to_string(k) + ")");
      }
    }
    return ResponseCurve::recovered(levels, std::move(table));
  } catch (const JsonFieldError& e) {
    return fail(ErrorCode::kInvalidInput, where + e.text());
  } catch (const Error& e) {
    return fail(ErrorCode::kInvalidInput, where + e.what());
  }
}

Status save_response(const std::filesystem::path& path, const ResponseCurve& curve) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return fail(ErrorCode::kIo, path.string() + ": cannot open for writing");
  out << response_to_json(curve);
  out.close();
  if (!out) return fail(ErrorCode::kIo, path.string() + ": write failed");
  return {};
}

Result<ResponseCurve> load_response(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::error_code ec;
    const bool exists = std::filesystem::exists(path, ec);
    return fail(exists ? ErrorCode::kIo : ErrorCode::kNotFound,
                path.string() + (exists ? ": cannot read" : ": no such file"));
  }
  std::ostringstream text;
  text << in.rdbuf();
  return response_from_json(text.str(), path.string());
}

}  // namespace omnilux
