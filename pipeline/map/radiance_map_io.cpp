#include "pipeline/map/radiance_map_io.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "core/checks.h"
#include "core/error.h"
#include "core/exr_io.h"
#include "core/json_file.h"
#include "core/rotation.h"

namespace omnilux {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr const char* kMeshFile = "mesh.ply";
constexpr const char* kFev1File = "fev1.exr";
constexpr const char* kJsonFile = "map.json";
// The preview colours map this percentile of the vertex luminance to white (lamps clip).
constexpr double kPreviewWhitePercentile = 0.95;

// The PLY layout this module writes and reads, exactly.
constexpr const char* kVertexProperties[] = {"float x",          "float y",          "float z",
                                             "uchar red",        "uchar green",      "uchar blue",
                                             "float radiance_r", "float radiance_g", "float radiance_b"};
constexpr const char* kFaceProperties[] = {"list uchar int vertex_indices", "float confidence", "uchar source"};
// Bytes of one vertex and one face of that layout: a header's counts are checked against
// the file's size before anything is allocated for them.
constexpr std::uintmax_t kPlyVertexBytes = 3 * 4 + 3 + 3 * 4;
constexpr std::uintmax_t kPlyFaceBytes = 1 + 3 * 4 + 4 + 1;
// Far above any sensor; keeps a lens's pixel arithmetic inside int.
constexpr std::int64_t kMaxImageSide = 1 << 16;

const char* source_name(TriangleSource s) {
  switch (s) {
    case TriangleSource::kStereo: return "stereo";
    case TriangleSource::kBand: return "band";
    case TriangleSource::kGround: return "ground";
    case TriangleSource::kLamp: return "lamp";
  }
  return "stereo";
}

template <class T>
void put(std::ostream& out, T v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);  // the machine is little-endian (x86-64, arm64)
}
template <class T>
bool get(std::istream& in, T& v) {
  return static_cast<bool>(in.read(reinterpret_cast<char*>(&v), sizeof v));
}

Status write_ply(const fs::path& path, const RadianceMap& map) {
  std::ofstream out(path, std::ios::binary);
  if (!out) return fail(ErrorCode::kIo, path.string() + ": cannot write");
  out << "ply\nformat binary_little_endian 1.0\ncomment omnilux radiance map: world frame, metres\n";
  out << "element vertex " << map.vertices.size() << "\n";
  for (const char* p : kVertexProperties) out << "property " << p << "\n";
  out << "element face " << map.triangles.size() << "\n";
  for (const char* p : kFaceProperties) out << "property " << p << "\n";
  out << "end_header\n";
  std::vector<double> lum;
  for (const auto& r : map.vertex_radiance_rgb) lum.push_back(0.2126 * r[0] + 0.7152 * r[1] + 0.0722 * r[2]);
  double white = 1;
  if (!lum.empty()) {
    std::vector<double> sorted = lum;
    const auto k = static_cast<std::size_t>(kPreviewWhitePercentile * static_cast<double>(sorted.size() - 1));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
    if (sorted[k] > 0) white = sorted[k];
  }
  for (std::size_t i = 0; i < map.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) put(out, static_cast<float>(map.vertices[i][k]));
    for (int k = 0; k < 3; ++k) {
      const double v = std::pow(std::clamp(map.vertex_radiance_rgb[i][k] / white, 0.0, 1.0), 1 / 2.2);
      put(out, static_cast<std::uint8_t>(std::lround(255 * v)));
    }
    for (int k = 0; k < 3; ++k) put(out, map.vertex_radiance_rgb[i][k]);
  }
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    put(out, static_cast<std::uint8_t>(3));
    for (int k = 0; k < 3; ++k) put(out, static_cast<std::int32_t>(map.triangles[t][k]));
    put(out, map.triangle_confidence[t]);
    put(out, static_cast<std::uint8_t>(map.triangle_source[t]));
  }
  if (!out) return fail(ErrorCode::kIo, path.string() + ": write failed");
  return {};
}

Status read_ply(const fs::path& path, RadianceMap& map) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(ErrorCode::kNotFound, path.string() + ": cannot open");
  auto bad = [&](const std::string& what) { return fail(ErrorCode::kInvalidInput, path.string() + ": " + what); };
  std::string line;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    if (line == "end_header") break;
    if (line.rfind("comment", 0) == 0) continue;
    header.push_back(line);
  }
  if (line != "end_header") return bad("no end_header");
  std::size_t nv = 0, nf = 0;
  std::vector<std::string> expected = {"ply", "format binary_little_endian 1.0"};
  if (header.size() != 2 + 1 + std::size(kVertexProperties) + 1 + std::size(kFaceProperties)) {
    return bad("header: not an omnilux radiance map mesh");
  }
  std::size_t h = 0;
  for (const auto& e : expected) {
    if (header[h++] != e) return bad("header: expected '" + e + "', got '" + header[h - 1] + "'");
  }
  if (std::sscanf(header[h++].c_str(), "element vertex %zu", &nv) != 1) return bad("header: element vertex");
  for (const char* p : kVertexProperties) {
    if (header[h++] != std::string("property ") + p) return bad("header: expected property " + std::string(p));
  }
  if (std::sscanf(header[h++].c_str(), "element face %zu", &nf) != 1) return bad("header: element face");
  for (const char* p : kFaceProperties) {
    if (header[h++] != std::string("property ") + p) return bad("header: expected property " + std::string(p));
  }
  std::error_code ec;
  const std::uintmax_t file_bytes = fs::file_size(path, ec);
  const auto offset = static_cast<std::streamoff>(in.tellg());
  const std::uintmax_t body = ec || offset < 0 ? 0 : file_bytes - std::min<std::uintmax_t>(file_bytes, offset);
  if (nv > body / kPlyVertexBytes || nf > (body - nv * kPlyVertexBytes) / kPlyFaceBytes) {
    return bad("truncated: the header's " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
               " faces do not fit in the file");
  }
  map.vertices.resize(nv);
  map.vertex_radiance_rgb.resize(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    float xyz[3];
    std::uint8_t rgb8[3];
    for (float& v : xyz) get(in, v);
    for (auto& v : rgb8) get(in, v);
    for (int k = 0; k < 3; ++k) get(in, map.vertex_radiance_rgb[i][k]);
    if (!in) return bad("truncated at vertex " + std::to_string(i));
    map.vertices[i] = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
  }
  map.triangles.resize(nf);
  map.triangle_confidence.resize(nf);
  map.triangle_source.resize(nf);
  for (std::size_t t = 0; t < nf; ++t) {
    std::uint8_t n = 0;
    std::uint8_t source = 0;
    get(in, n);
    if (in && n != 3) return bad("face " + std::to_string(t) + ": not a triangle");
    for (int k = 0; k < 3; ++k) get(in, map.triangles[t][k]);
    get(in, map.triangle_confidence[t]);
    get(in, source);
    if (!in) return bad("truncated at face " + std::to_string(t));
    if (source > static_cast<std::uint8_t>(TriangleSource::kLamp)) return bad("face " + std::to_string(t) + ": source");
    map.triangle_source[t] = static_cast<TriangleSource>(source);
  }
  return {};
}


// Throws JsonFieldError naming the field under "stats".
MapBuildStats stats_from_json(const json& j) {
  MapBuildStats s;
  json_object(j, "stats");
  auto i = [&](const char* key, int& v) {
    if (const json* x = json_member(j, "stats", key)) {
      v = static_cast<int>(json_integer(*x, json_field("stats", key), std::numeric_limits<int>::min(),
                                        std::numeric_limits<int>::max()));
    }
  };
  auto d = [&](const char* key, double& v) {
    if (const json* x = json_member(j, "stats", key)) v = json_number(*x, json_field("stats", key));
  };
  i("features_fev1", s.features_fev1);
  i("features_fev2", s.features_fev2);
  i("blob_points_fev1", s.blob_points_fev1);
  i("blob_points_fev2", s.blob_points_fev2);
  i("candidate_pairs", s.candidate_pairs);
  i("matched_unique", s.matched_unique);
  i("matched_by_depth_prior", s.matched_by_depth_prior);
  i("matched_by_nearest_pixel", s.matched_by_nearest_pixel);
  i("matched_by_mutual_best", s.matched_by_mutual_best);
  i("matched_by_radiance", s.matched_by_radiance);
  i("rejected_ambiguous", s.rejected_ambiguous);
  i("rejected_other_lamp", s.rejected_other_lamp);
  i("rejected_parallel", s.rejected_parallel);
  i("rejected_behind", s.rejected_behind);
  i("points", s.points);
  i("spikes_removed", s.spikes_removed);
  i("triangles_occlusion_edge", s.triangles_occlusion_edge);
  i("triangles_stereo", s.triangles_stereo);
  i("triangles_band", s.triangles_band);
  i("triangles_ground", s.triangles_ground);
  i("lamps", s.lamps);
  i("lamps_inconsistent", s.lamps_inconsistent);
  i("triangles_lamp", s.triangles_lamp);
  i("triangles_before_lamps", s.triangles_before_lamps);
  d("mean_confidence", s.mean_confidence);
  d("clipped_fraction_fev1", s.clipped_fraction_fev1);
  d("clipped_fraction_fev2", s.clipped_fraction_fev2);
  d("clipped_flux_share_fev1", s.clipped_flux_share_fev1);
  if (const json* x = json_member(j, "stats", "clipped_flux_factor")) {
    s.clipped_flux_factor = json_numbers_n<3>(*x, "stats.clipped_flux_factor");
  }
  i("bright_blobs_fev1", s.bright_blobs_fev1);
  i("bright_blobs_untriangulated", s.bright_blobs_untriangulated);
  i("bright_blobs_near_baseline", s.bright_blobs_near_baseline);
  i("blobs_by_extra_view", s.blobs_by_extra_view);
  d("falloff_slope", s.falloff_slope);
  d("falloff_slope_sigma", s.falloff_slope_sigma);
  d("falloff_residual_slope", s.falloff_residual_slope);
  d("falloff_residual_sigma", s.falloff_residual_sigma);
  if (const json* stages = json_member(j, "stats", "stage_ms"); stages != nullptr && stages->is_object()) {
    for (const auto& [k, v] : stages->items()) s.stage_ms.emplace_back(k, json_number(v, "stats.stage_ms." + k));
  }
  if (const json* list = json_member(j, "stats", "warnings")) {
    // {"name", "message"} objects; a plain string is a map saved before warnings had names.
    if (!list->is_array()) throw JsonFieldError{"stats.warnings", "must be an array"};
    for (std::size_t k = 0; k < list->size(); ++k) {
      const json& w = (*list)[k];
      if (w.is_string()) {
        s.warnings.push_back({"", w.get<std::string>()});
      } else if (w.is_object() && w.value("name", json()).is_string() && w.value("message", json()).is_string()) {
        s.warnings.push_back({w["name"].get<std::string>(), w["message"].get<std::string>()});
      } else {
        throw JsonFieldError{json_index("stats.warnings", k), "a warning is a string or {\"name\", \"message\"}"};
      }
    }
  }
  return s;
}

// A file of the map's folder named in map.json: a plain name, so that the map reads
// nothing outside its folder.
std::string folder_file(const json& j, const char* key, const std::string& fallback) {
  const json* v = json_member(j, "", key);
  if (v == nullptr) return fallback;
  const std::string name = json_string(*v, key);
  if (name.find('/') != std::string::npos || name == "." || name == "..") {
    throw JsonFieldError{key, "must be the name of a file in the map's folder"};
  }
  return name;
}

}  // namespace

json stats_to_json(const MapBuildStats& s) {
  json stages = json::object();
  for (const auto& [name, ms] : s.stage_ms) stages[name] = ms;
  json warnings = json::array();
  for (const MapWarning& w : s.warnings) warnings.push_back({{"name", w.name}, {"message", w.message}});
  return {{"features_fev1", s.features_fev1},
          {"features_fev2", s.features_fev2},
          {"blob_points_fev1", s.blob_points_fev1},
          {"blob_points_fev2", s.blob_points_fev2},
          {"candidate_pairs", s.candidate_pairs},
          {"matched_unique", s.matched_unique},
          {"matched_by_depth_prior", s.matched_by_depth_prior},
          {"matched_by_nearest_pixel", s.matched_by_nearest_pixel},
          {"matched_by_mutual_best", s.matched_by_mutual_best},
          {"matched_by_radiance", s.matched_by_radiance},
          {"rejected_ambiguous", s.rejected_ambiguous},
          {"rejected_other_lamp", s.rejected_other_lamp},
          {"rejected_parallel", s.rejected_parallel},
          {"rejected_behind", s.rejected_behind},
          {"points", s.points},
          {"spikes_removed", s.spikes_removed},
          {"triangles_occlusion_edge", s.triangles_occlusion_edge},
          {"triangles_stereo", s.triangles_stereo},
          {"triangles_band", s.triangles_band},
          {"triangles_ground", s.triangles_ground},
          {"lamps", s.lamps},
          {"lamps_inconsistent", s.lamps_inconsistent},
          {"triangles_lamp", s.triangles_lamp},
          {"triangles_before_lamps", s.triangles_before_lamps},
          {"mean_confidence", s.mean_confidence},
          {"clipped_fraction_fev1", s.clipped_fraction_fev1},
          {"clipped_fraction_fev2", s.clipped_fraction_fev2},
          {"clipped_flux_share_fev1", s.clipped_flux_share_fev1},
          {"clipped_flux_factor", s.clipped_flux_factor},
          {"bright_blobs_fev1", s.bright_blobs_fev1},
          {"bright_blobs_untriangulated", s.bright_blobs_untriangulated},
          {"bright_blobs_near_baseline", s.bright_blobs_near_baseline},
          {"blobs_by_extra_view", s.blobs_by_extra_view},
          {"falloff_slope", s.falloff_slope},
          {"falloff_slope_sigma", s.falloff_slope_sigma},
          {"falloff_residual_slope", s.falloff_residual_slope},
          {"falloff_residual_sigma", s.falloff_residual_sigma},
          {"stage_ms", stages},
          {"warnings", warnings}};
}

json fisheye_camera_to_json(const FisheyeCamera& camera) {
  const auto& in = camera.intrinsics();
  const auto& pose = camera.pose();
  const auto euler = euler_deg_from_rotation(pose.world_from_camera);
  json r = json::array();
  for (int i = 0; i < 3; ++i) r.push_back({pose.world_from_camera(i, 0), pose.world_from_camera(i, 1), pose.world_from_camera(i, 2)});
  return {{"model", "equidistant"},
          {"width", in.width},
          {"height", in.height},
          {"f_px", in.f_px},
          {"cx", in.cx},
          {"cy", in.cy},
          {"distortion", in.distortion},
          {"position_m", {pose.position_m.x(), pose.position_m.y(), pose.position_m.z()}},
          {"rotation_deg", {euler[0], euler[1], euler[2]}},
          {"world_from_camera", r}};
}

Result<FisheyeIntrinsics> fisheye_intrinsics_from_json(const json& j, const std::string& source) {
  try {
    if (const json* model = json_member(j, "", "model");
        model != nullptr && json_string(*model, "model").rfind("equidistant", 0) != 0) {
      return fail(ErrorCode::kInvalidInput, source + ": model: expected \"equidistant\"");
    }
    FisheyeIntrinsics in;
    in.width = static_cast<int>(json_integer(json_required(j, "", "width"), "width", 1, kMaxImageSide));
    in.height = static_cast<int>(json_integer(json_required(j, "", "height"), "height", 1, kMaxImageSide));
    in.f_px = json_number(json_required(j, "", "f_px"), "f_px");
    in.cx = json_number(json_required(j, "", "cx"), "cx");
    in.cy = json_number(json_required(j, "", "cy"), "cy");
    if (const json* d = json_member(j, "", "distortion")) in.distortion = json_numbers(*d, "distortion");
    const Problems problems = in.validate();
    if (!problems.empty()) {
      return fail(ErrorCode::kInvalidInput, source + ": " + problems.front().field + ": " + problems.front().message);
    }
    return in;
  } catch (const JsonFieldError& e) {
    return fail(ErrorCode::kInvalidInput, source + ": " + e.text());
  }
}

Result<FisheyeCamera> fisheye_camera_from_json(const json& j, const std::string& source) {
  if (!j.is_object() || !j.contains("model")) return fail(ErrorCode::kInvalidInput, source + ": model: missing");
  Result<FisheyeIntrinsics> in = fisheye_intrinsics_from_json(j, source);
  if (!in) return in.error();
  try {
    CameraPose pose;
    const auto p =
        json_numbers_n<3>(json_required(j, "", "position_m"), "position_m", check::kCoordinateM);
    pose.position_m = Eigen::Vector3d(p[0], p[1], p[2]);
    if (const json* rows = json_member(j, "", "world_from_camera")) {
      if (!rows->is_array() || rows->size() != 3) {
        throw JsonFieldError{"world_from_camera", "must be 3 rows of 3 finite numbers"};
      }
      for (int a = 0; a < 3; ++a) {
        const auto row = json_numbers_n<3>((*rows)[a], json_index("world_from_camera", a));
        for (int b = 0; b < 3; ++b) pose.world_from_camera(a, b) = row[b];
      }
      constexpr double kOrthonormalTol = 1e-6;  // a rotation written with full precision
      if ((pose.world_from_camera * pose.world_from_camera.transpose() - Eigen::Matrix3d::Identity()).norm() > kOrthonormalTol ||
          pose.world_from_camera.determinant() < 0) {
        return fail(ErrorCode::kInvalidInput, source + ": world_from_camera: not a rotation");
      }
    } else {
      pose.world_from_camera =
          rotation_from_euler_deg(
          json_numbers_n<3>(json_required(j, "", "rotation_deg"), "rotation_deg", check::kAngleDeg));
    }
    return FisheyeCamera(*in, pose);
  } catch (const JsonFieldError& e) {
    return fail(ErrorCode::kInvalidInput, source + ": " + e.text());
  } catch (const Error& e) {
    return fail(ErrorCode::kInvalidInput, source + ": " + e.what());
  }
}

Status save_radiance_map(const fs::path& dir, const RadianceMap& map) {
  try {
    map.check_consistent();
  } catch (const Error& e) {
    return fail(ErrorCode::kInvalidArgument, e.what());
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return fail(ErrorCode::kIo, dir.string() + ": cannot create: " + ec.message());
  if (auto s = write_ply(dir / kMeshFile, map); !s) return s;
  if (!map.fev1_radiance.empty()) {
    ExrImage exr;
    exr.bgr = map.fev1_radiance;
    cv::Mat mask;
    map.fev1_mask.convertTo(mask, CV_32F, 1.0 / 255);
    exr.planes.push_back({"mask", mask});
    if (!map.fev1_lamp.empty()) {
      cv::Mat lamp;
      map.fev1_lamp.convertTo(lamp, CV_32F);  // lamp indices, exact in float up to 2^24
      exr.planes.push_back({"lamp", lamp});
    }
    if (!map.fev1_clipped.empty()) {
      cv::Mat clipped = map.fev1_clipped != 0;
      clipped.convertTo(clipped, CV_32F, 1.0 / 255);
      exr.planes.push_back({"clipped", clipped});
    }
    if (auto s = write_exr(dir / kFev1File, exr); !s) return s;
  }
  json j = {{"format", "omnilux radiance map"},
            {"version", kRadianceMapFormatVersion},
            {"mesh", kMeshFile},
            {"fev1_radiance", map.fev1_radiance.empty() ? "" : kFev1File},
            {"ground_height_m", map.ground_height_m},
            {"triangle_sources", {source_name(TriangleSource::kStereo), source_name(TriangleSource::kBand),
                                  source_name(TriangleSource::kGround), source_name(TriangleSource::kLamp)}},
            {"stats", stats_to_json(map.stats)}};
  if (map.fev1) j["fev1"] = fisheye_camera_to_json(*map.fev1);
  if (map.fev2) j["fev2"] = fisheye_camera_to_json(*map.fev2);
  if (!map.lamps.empty()) {
    json lamps = json::array();
    for (const MapLamp& l : map.lamps) {
      lamps.push_back({{"point_m", {l.point.x(), l.point.y(), l.point.z()}},
                       {"normal", {l.normal.x(), l.normal.y(), l.normal.z()}},
                       {"background_rgb", {l.background_rgb.x(), l.background_rgb.y(), l.background_rgb.z()}},
                       {"points", l.points}});
    }
    j["lamps"] = lamps;
  }
  if (!map.falloff_correction.empty()) {
    const FalloffCorrection& c = map.falloff_correction;
    j["falloff_correction"] = {{"model", "exp(sum_k a_k theta^(2k)), theta off the axis in radians"},
                               {"log_coefficients", c.log_coefficients},
                               {"sigma", c.sigma},
                               {"samples", c.samples}};
  }
  const fs::path path = dir / kJsonFile;
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) return fail(ErrorCode::kIo, path.string() + ": write failed");
  return {};
}

Result<RadianceMap> load_radiance_map(const fs::path& dir) {
  const fs::path json_path = dir / kJsonFile;
  Result<json> read = read_json_file(json_path);
  if (!read.ok()) return read.error();
  const json& j = *read;
  const std::string source = json_path.string();
  RadianceMap map;
  std::string mesh_file, fev1_file;
  try {
    const json* version = json_member(j, "", "version");
    if (version == nullptr || !version->is_number_integer() || *version != kRadianceMapFormatVersion) {
      return fail(ErrorCode::kInvalidInput,
                  source + ": version: expected " + std::to_string(kRadianceMapFormatVersion));
    }
    map.ground_height_m =
        json_number(json_required(j, "", "ground_height_m"), "ground_height_m", check::kCoordinateM);
    if (const json* stats = json_member(j, "", "stats")) map.stats = stats_from_json(*stats);
    if (const json* lamps = json_member(j, "", "lamps")) {
      if (!lamps->is_array()) throw JsonFieldError{"lamps", "must be an array"};
      for (std::size_t i = 0; i < lamps->size(); ++i) {
        const json& l = (*lamps)[i];
        const std::string at = json_index("lamps", i);
        MapLamp lamp;
        const auto p =
            json_numbers_n<3>(json_required(l, at, "point_m"), json_field(at, "point_m"), check::kCoordinateM);
        const auto n = json_numbers_n<3>(json_required(l, at, "normal"), json_field(at, "normal"));
        const auto b = json_numbers_n<3>(json_required(l, at, "background_rgb"), json_field(at, "background_rgb"),
                                         check::kRadiance);
        lamp.point = Eigen::Vector3d(p[0], p[1], p[2]);
        lamp.normal = Eigen::Vector3d(n[0], n[1], n[2]);
        // Saved as a unit vector with full precision; far from one it is no direction.
        constexpr double kUnitTolerance = 1e-3;
        if (std::abs(lamp.normal.norm() - 1) > kUnitTolerance) {
          throw JsonFieldError{json_field(at, "normal"), "must be a unit vector"};
        }
        lamp.normal.normalize();
        lamp.background_rgb = Eigen::Vector3d(b[0], b[1], b[2]).cast<float>();
        if (const json* points = json_member(l, at, "points")) {
          lamp.points = static_cast<int>(
              json_integer(*points, json_field(at, "points"), 0, std::numeric_limits<int>::max()));
        }
        map.lamps.push_back(lamp);
      }
    }
    if (const json* c = json_member(j, "", "falloff_correction")) {
      const std::string at = "falloff_correction";
      map.falloff_correction.log_coefficients =
          json_numbers(json_required(*c, at, "log_coefficients"), json_field(at, "log_coefficients"));
      if (const json* sigma = json_member(*c, at, "sigma")) {
        map.falloff_correction.sigma = json_numbers(*sigma, json_field(at, "sigma"));
      }
      if (const json* samples = json_member(*c, at, "samples")) {
        map.falloff_correction.samples = static_cast<int>(
            json_integer(*samples, json_field(at, "samples"), 0, std::numeric_limits<int>::max()));
      }
    }
    mesh_file = folder_file(j, "mesh", kMeshFile);
    fev1_file = folder_file(j, "fev1_radiance", "");
  } catch (const JsonFieldError& e) {
    return fail(ErrorCode::kInvalidInput, source + ": " + e.text());
  }
  for (const char* key : {"fev1", "fev2"}) {
    if (!j.contains(key)) continue;
    auto camera = fisheye_camera_from_json(j[key], source + ": " + key);
    if (!camera) return camera.error();
    (std::string(key) == "fev1" ? map.fev1 : map.fev2) = *camera;
  }
  if (auto s = read_ply(dir / mesh_file, map); !s) return s.error();
  if (!fev1_file.empty()) {
    auto exr = read_exr(dir / fev1_file);
    if (!exr) return exr.error();
    map.fev1_radiance = exr->bgr;
    const ExrPlane* mask = exr->plane("mask");
    if (!mask) return fail(ErrorCode::kInvalidInput, (dir / fev1_file).string() + ": no mask plane");
    cv::Mat m;
    mask->values.convertTo(m, CV_8U, 255);
    map.fev1_mask = m;
    if (const ExrPlane* lamp = exr->plane("lamp")) lamp->values.convertTo(map.fev1_lamp, CV_16U);
    if (const ExrPlane* clipped = exr->plane("clipped")) clipped->values.convertTo(map.fev1_clipped, CV_8U, 255);
  }
  try {
    map.check_consistent();
  } catch (const Error& e) {
    return fail(ErrorCode::kInvalidInput, dir.string() + ": " + e.what());
  }
  return map;
}

}  // namespace omnilux
