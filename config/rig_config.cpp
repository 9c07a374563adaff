#include "config/rig_config.h"

#include <charconv>
#include <cmath>
#include <map>
#include <set>

#include "core/checks.h"
#include "core/log.h"

namespace omnilux {

bool is_loopback_host(const std::string& host) {
  if (host == "localhost" || host == "::1") return true;
  return host.rfind("127.", 0) == 0;
}

std::optional<HostPort> parse_host_port(const std::string& text) {
  HostPort out;
  std::string port;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos || close + 1 >= text.size() || text[close + 1] != ':') return std::nullopt;
    out.host = text.substr(1, close - 1);
    port = text.substr(close + 2);
  } else {
    const auto colon = text.rfind(':');
    if (colon == std::string::npos || text.find(':') != colon) return std::nullopt;
    out.host = text.substr(0, colon);
    port = text.substr(colon + 1);
  }
  if (out.host.empty() || port.empty()) return std::nullopt;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), out.port);
  if (ec != std::errc() || end != port.data() + port.size() || out.port < 1 || out.port > 65535) {
    return std::nullopt;
  }
  return out;
}

Problems DaemonOptions::validate() const {
  Problems problems;
  if (state_dir.empty()) problems.push_back({"state_dir", "must not be empty"});
  if (!parse_log_level(log_level)) problems.push_back({"log_level", "is not a log level"});
  if (!http_listen.empty()) {
    const auto hp = parse_host_port(http_listen);
    if (!hp) {
      problems.push_back({"http_listen", "must be HOST:PORT with a port in 1..65535, or empty to disable"});
    } else if (!is_loopback_host(hp->host) && http_token.empty()) {
      problems.push_back({"http_token", "listening on the non-loopback address " + hp->host + " requires a token"});
    }
  }
  return problems;
}

Problems OutputOptions::validate() const {
  Problems problems;
  switch (kind) {
    case OutputKind::kWindow:
      if (monitor < 0) problems.push_back({"monitor", "must be a monitor index, 0 or more"});
      break;
    case OutputKind::kFiles:
      if (dir.empty()) problems.push_back({"dir", "must not be empty"});
      if (every_n < 1) problems.push_back({"every_n", "must be at least 1"});
      break;
    case OutputKind::kHttp:
      if (!(stream_fps > 0 && stream_fps <= 120)) problems.push_back({"stream_fps", "must be in (0, 120]"});
      if (jpeg_quality < 1 || jpeg_quality > 100) problems.push_back({"jpeg_quality", "must be in [1, 100]"});
      break;
  }
  return problems;
}

Problems RigConfig::validate() const {
  Problems problems;
  append_problems(problems, "daemon", daemon.validate());
  append_problems(problems, "board", board.validate());
  append_problems(problems, "hdr", hdr.validate());
  append_problems(problems, "map", map.validate());
  append_problems(problems, "render", render.validate());
  append_problems(problems, "photometry", photometry.validate());

  std::map<std::string, std::size_t> names;
  std::map<std::string, std::size_t> position_owner;
  std::size_t viewports = 0;
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const std::string path = "cameras[" + std::to_string(i) + "]";
    const CameraOptions& c = cameras[i];
    append_problems(problems, path, c.validate());
    if (!c.name.empty()) {
      if (auto [it, inserted] = names.emplace(c.name, i); !inserted) {
        problems.push_back({path + ".name", "camera name \"" + c.name + "\" is already used by cameras[" +
                                                std::to_string(it->second) + "]"});
      }
    }
    if (c.role == CameraRole::kViewport) ++viewports;
    for (std::size_t k = 0; k < c.positions.size(); ++k) {
      const std::string& tag = c.positions[k].tag;
      if (!is_capture_tag(tag)) continue;
      if (auto [it, inserted] = position_owner.emplace(tag, i); !inserted && it->second != i) {
        problems.push_back({path + ".positions[" + std::to_string(k) + "].tag",
                            "position " + tag + " is already taken by cameras[" + std::to_string(it->second) + "]"});
      }
    }
  }
  if (cameras.empty()) {
    problems.push_back({"cameras", "the rig needs a viewport camera and a fisheye camera ([[cameras]])"});
  } else {
    if (viewports != 1) {
      problems.push_back({"cameras", "the rig needs exactly one camera with role = \"viewport\", found " +
                                         std::to_string(viewports)});
    }
    bool any_fisheye = false;
    for (const CameraOptions& c : cameras) any_fisheye = any_fisheye || c.role == CameraRole::kFisheye;
    if (!any_fisheye) {
      problems.push_back({"cameras", "the rig needs a camera with role = \"fisheye\" for the radiance map"});
    } else {
      for (const char* tag : {"C1", "C2"}) {
        if (!position_owner.count(tag)) {
          problems.push_back({"cameras", std::string("no fisheye camera has a capture position ") + tag +
                                             ": omni-directional stereo needs C1 and C2"});
        }
      }
      check_stereo_baseline(problems);
    }
  }

  std::map<std::string, std::size_t> object_names;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string path = "objects[" + std::to_string(i) + "]";
    append_problems(problems, path, objects[i].validate());
    if (!objects[i].name.empty()) {
      if (auto [it, inserted] = object_names.emplace(objects[i].name, i); !inserted) {
        problems.push_back({path + ".name", "object name \"" + objects[i].name + "\" is already used by objects[" +
                                                std::to_string(it->second) + "]"});
      }
    }
  }

  std::map<OutputKind, std::size_t> output_kinds;
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const std::string path = "outputs[" + std::to_string(i) + "]";
    append_problems(problems, path, outputs[i].validate());
    const OutputKind kind = outputs[i].kind;
    if (kind != OutputKind::kFiles) {
      if (auto [it, inserted] = output_kinds.emplace(kind, i); !inserted) {
        problems.push_back({path + ".kind", "only one output of this kind is allowed; outputs[" +
                                                std::to_string(it->second) + "] is one already"});
      }
    }
    if (kind == OutputKind::kHttp && daemon.http_listen.empty()) {
      problems.push_back({path + ".kind", "an http output needs daemon.http_listen to be set"});
    }
  }
  return problems;
}

void RigConfig::check_stereo_baseline(Problems& problems) const {
  // Depth from two views errs as distance² / baseline: below a centimetre, a room a few
  // metres away is no longer triangulated but guessed.
  constexpr double kMinBaselineM = 0.01;
  const CapturePosition* c1 = nullptr;
  const CapturePosition* c2 = nullptr;
  std::string c2_field;
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    for (std::size_t k = 0; k < cameras[i].positions.size(); ++k) {
      const CapturePosition& p = cameras[i].positions[k];
      if (p.tag == "C1" && !c1) c1 = &p;
      if (p.tag == "C2" && !c2) {
        c2 = &p;
        c2_field = "cameras[" + std::to_string(i) + "].positions[" + std::to_string(k) + "].position_m";
      }
    }
  }
  if (!c1 || !c2) return;
  double d2 = 0;
  for (std::size_t a = 0; a < 3; ++a) d2 += (c1->position_m[a] - c2->position_m[a]) * (c1->position_m[a] - c2->position_m[a]);
  if (!(std::sqrt(d2) >= kMinBaselineM)) {
    problems.push_back({c2_field, "C2 must be at least " + check::format_number(kMinBaselineM) +
                                      " m from C1 (the stereo baseline), is " + check::format_number(std::sqrt(d2)) + " m"});
  }
}

const CameraOptions* RigConfig::find_camera(const std::string& name) const {
  for (const CameraOptions& c : cameras) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

}  // namespace omnilux
