#include "render/relight.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/log.h"
#include "render/embree_scene.h"
#include "render/layer_renderer.h"
#include "render/light_integrator.h"
#include "render/light_transfer.h"
#include "render/map_radiance_field.h"

namespace omnilux {

Eigen::Vector3d E1Grid::at(double x, double y) const {
  const double fx = x / step, fy = y / step;
  const int x0 = std::clamp(static_cast<int>(fx), 0, width - 2), y0 = std::clamp(static_cast<int>(fy), 0, height - 2);
  const double ax = std::clamp(fx - x0, 0.0, 1.0), ay = std::clamp(fy - y0, 0.0, 1.0);
  return (1 - ay) * ((1 - ax) * at_node(x0, y0) + ax * at_node(x0 + 1, y0)) +
         ay * ((1 - ax) * at_node(x0, y0 + 1) + ax * at_node(x0 + 1, y0 + 1));
}

double E1Grid::max_coeff() const {
  double m = 0;
  for (const auto& e : values) m = std::max(m, e.maxCoeff());
  return m;
}

void TransferRows::append(std::uint32_t at, const LightSplit& split, double divisor) {
  if (begin.empty()) begin.push_back(0);
  index.push_back(at);
  for (std::uint16_t k : split.touched()) {
    const Eigen::Vector3d v = split.parts()[k] / divisor;
    entries.push_back({k, {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())}});
  }
  begin.push_back(static_cast<std::uint32_t>(entries.size()));
}

void TransferRows::append(const TransferRows& other) {
  if (other.index.empty()) return;
  if (begin.empty()) begin.push_back(0);
  const std::uint32_t offset = static_cast<std::uint32_t>(entries.size());
  index.insert(index.end(), other.index.begin(), other.index.end());
  sample_at.insert(sample_at.end(), other.sample_at.begin(), other.sample_at.end());
  sample_weight.insert(sample_weight.end(), other.sample_weight.begin(), other.sample_weight.end());
  for (std::size_t r = 1; r < other.begin.size(); ++r) begin.push_back(offset + other.begin[r]);
  entries.insert(entries.end(), other.entries.begin(), other.entries.end());
}

Eigen::Vector3d TransferRows::relit(std::size_t r, const std::vector<Eigen::Vector3d>& scales) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::uint32_t e = begin[r]; e < begin[r + 1]; ++e) {
    const Entry& entry = entries[e];
    const Eigen::Vector3d& s = scales[entry.component];
    sum += Eigen::Vector3d(s.x() * entry.rgb[0], s.y() * entry.rgb[1], s.z() * entry.rgb[2]);
  }
  return sum;
}

std::size_t TransferRows::bytes() const {
  return index.size() * sizeof(std::uint32_t) + begin.size() * sizeof(std::uint32_t) + entries.size() * sizeof(Entry) +
         sample_at.size() * sizeof(Eigen::Vector2f) + sample_weight.size() * sizeof(float);
}

std::size_t LightTransfer::bytes() const {
  return objects.bytes() + blocked.bytes() + e1.bytes() + coverage.total() * coverage.elemSize() +
         lattice_mean.total() + bright_labels.total() * bright_labels.elemSize() +
         probe_rays.size() * (sizeof(Ray) + sizeof(Eigen::Vector3f) + sizeof(std::uint16_t)) +
         surface_vertices.size() * sizeof(Eigen::Vector3f) + surface_triangles.size() * sizeof(Eigen::Vector3i) +
         region_pixel.size() * (sizeof(std::uint32_t) + sizeof(Eigen::Vector3f));
}

std::size_t transfer_memory_bytes(const LightTransfer& transfer) { return transfer.bytes(); }
std::size_t transfer_components(const LightTransfer& transfer) {
  return transfer.basis ? transfer.basis->size() : 0;
}

namespace {

// A probe whose old light is a bright region's: its scale is the region's, measured on
// FEV1's pixels, not along the probe.
constexpr std::uint16_t kBrightProbe = 0xffff;

Eigen::Vector3d bgr_sum(const cv::Vec3f& v) { return {v[2], v[1], v[0]}; }

}  // namespace

std::shared_ptr<const LightBasis> measure_light_for_transfer(LightTransfer& transfer, const MapRadianceField& field,
                                                             const ObjectScene& objects) {
  const RadianceMap& map = field.map();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < objects.objects().size(); ++k) centroid += objects.bounds(k).centre;
  centroid /= static_cast<double>(std::max<std::size_t>(1, objects.objects().size()));
  const float threshold = importance_threshold(field, centroid);
  int groups = 0;
  if (map.fev1 && !map.fev1_radiance.empty() && std::isfinite(threshold)) {
    transfer.bright_labels = bright_region_labels(map, threshold, &groups);
    transfer.region_sum.assign(static_cast<std::size_t>(groups), Eigen::Vector3d::Zero());
    for (int y = 0; y < map.fev1_radiance.rows; ++y) {
      const cv::Vec3f* row = map.fev1_radiance.ptr<cv::Vec3f>(y);
      const std::int32_t* label = transfer.bright_labels.ptr<std::int32_t>(y);
      for (int x = 0; x < map.fev1_radiance.cols; ++x) {
        if (label[x] <= 0) continue;
        transfer.region_sum[static_cast<std::size_t>(label[x] - 1)] += bgr_sum(row[x]);
        transfer.region_pixel.push_back(static_cast<std::uint32_t>(y * map.fev1_radiance.cols + x));
        transfer.region_radiance.push_back(bgr_sum(row[x]).cast<float>());
      }
    }
  }
  transfer.bright_threshold = threshold;
  if (groups > kMaxBrightRegions) {
    module_logger("render")->warn(
        "no light transfer kept: FEV1 has {} bright regions above the importance threshold (at most {}); a change of "
        "light will be rendered in full",
        groups, kMaxBrightRegions);
    return nullptr;
  }
  const std::optional<std::uint32_t> table =
      field.has_table() ? std::optional<std::uint32_t>(field.table_primitive()) : std::nullopt;
  auto basis = std::make_shared<const LightBasis>(centroid, kRelightDimFrequency, static_cast<std::uint32_t>(groups),
                                                  table, threshold);
  transfer.basis = basis;

  // The probes: a dome from each object's centre.
  const GeodesicDome dome(kRelightProbeFrequency);
  for (std::size_t k = 0; k < objects.objects().size(); ++k) {
    for (const Eigen::Vector3d& d : dome.directions()) transfer.probe_rays.push_back(Ray{objects.bounds(k).centre, d});
  }
  std::vector<FieldHit> hits(transfer.probe_rays.size());
  transfer.probe_radiance.resize(hits.size());
  field.trace(transfer.probe_rays, hits, transfer.probe_radiance);
  transfer.probe_component.resize(hits.size());
  for (std::size_t i = 0; i < hits.size(); ++i) {
    transfer.probe_component[i] =
        transfer.probe_radiance[i].maxCoeff() > threshold ? kBrightProbe : basis->of_hit(hits[i]);
  }
  for (const Eigen::Vector3d& v : map.vertices) transfer.surface_vertices.push_back(v.cast<float>());
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kLamp) transfer.surface_triangles.push_back(map.triangles[t]);
  }
  if (map.fev1) {
    transfer.fev1_position = map.fev1->pose().position_m;
    transfer.fev1_rotation = map.fev1->pose().world_from_camera;
  }
  if (map.fev2) {
    transfer.fev2_position = map.fev2->pose().position_m;
    transfer.fev2_rotation = map.fev2->pose().world_from_camera;
  }
  return basis;
}

namespace {

double turn_between(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = std::clamp(0.5 * ((a.transpose() * b).trace() - 1), -1.0, 1.0);
  return std::acos(c);
}

Status check_pose(const char* name, const std::optional<FisheyeCamera>& camera, const Eigen::Vector3d& position,
                  const Eigen::Matrix3d& rotation) {
  if (!camera) return fail(ErrorCode::kUnsupported, std::string("the new map has no ") + name);
  const double shift = (camera->pose().position_m - position).norm();
  const double turn = turn_between(camera->pose().world_from_camera, rotation);
  if (shift > kRelightMaxPoseShiftM || turn > kRelightMaxPoseTurnRad) {
    char text[200];
    std::snprintf(text, sizeof text, "%s moved by %.1f mm and %.2f° since the transfer was rendered", name,
                  1000 * shift, turn * 180 / std::numbers::pi);
    return fail(ErrorCode::kUnsupported, text);
  }
  return {};
}

// The share of the new map's stereo points off the old map's surfaces, seen from the
// new C1 (whose pose the caller checked).
double moved_point_share(const LightTransfer& transfer, const RadianceMap& map) {
  if (transfer.surface_triangles.empty() || !map.fev1) return 0;
  std::vector<std::uint8_t> stereo(map.vertices.size(), 0);
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kStereo) continue;
    for (int c = 0; c < 3; ++c) stereo[static_cast<std::size_t>(map.triangles[t][c])] = 1;
  }
  EmbreeScene scene;
  scene.add_triangle_mesh(transfer.surface_vertices, transfer.surface_triangles);
  scene.commit();
  const Eigen::Vector3d c1 = map.fev1->pose().position_m;
  std::size_t points = 0, moved = 0;
  for (std::size_t v = 0; v < map.vertices.size(); ++v) {
    if (!stereo[v]) continue;
    const Eigen::Vector3d to = map.vertices[v] - c1;
    const double d = to.norm();
    if (!(d > 0) || !std::isfinite(d)) continue;
    ++points;
    const RayHit hit = scene.intersect(TraceRay::from(Ray{c1, to / d}));
    if (!hit.hit() || !(std::abs(hit.t - d) <= kRelightMovedDistance * d)) ++moved;
  }
  return points > 0 ? static_cast<double>(moved) / points : 0;
}

void check_stop(const std::stop_token& stop) {
  if (stop.stop_requested()) throw Error(ErrorCode::kCancelled, "the relight was cancelled");
}

}  // namespace

namespace {

Result<RelightResult> relight_checked(const LightTransfer& transfer, const RadianceMap& map,
                                      const std::optional<TablePatch>& table, const std::stop_token& stop) {
  const auto start = std::chrono::steady_clock::now();
  if (!transfer.basis) return fail(ErrorCode::kUnsupported, "the transfer is empty");
  const LightBasis& basis = *transfer.basis;
  if (table.has_value() != basis.has_table()) {
    return fail(ErrorCode::kUnsupported, table ? "the transfer was rendered without the table top"
                                               : "the transfer was rendered with the table top, the relight has none");
  }
  if (Status s = check_pose("FEV1", map.fev1, transfer.fev1_position, transfer.fev1_rotation); !s.ok()) return s.error();
  if (Status s = check_pose("FEV2", map.fev2, transfer.fev2_position, transfer.fev2_rotation); !s.ok()) return s.error();
  RelightResult out;
  out.scales.assign(basis.size(), Eigen::Vector3d::Ones());
  // What the scales leave unexplained, and the new light, as flux (radiance times the
  // solid angle of a probe or of a FEV1 pixel), for the estimated error.
  double residual = 0, light = 0;

  // 1. The bright regions, on FEV1's pixels: the same pixels, so the same patches.
  if (!transfer.bright_labels.empty()) {
    const cv::Mat& image = map.fev1_radiance;
    if (image.size() != transfer.bright_labels.size() || map.fev1_mask.size() != image.size()) {
      return fail(ErrorCode::kUnsupported, "FEV1's image size changed since the transfer was rendered");
    }
    cv::Mat near_old;
    const int d = 2 * kRelightBrightDilationPx + 1;
    cv::dilate(transfer.bright_labels > 0, near_old, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(d, d)));
    double new_outside = 0, old_total = 0, valid = 0;
    for (const Eigen::Vector3d& s : transfer.region_sum) old_total += s.sum();
    for (int y = 0; y < image.rows; ++y) {
      const cv::Vec3f* row = image.ptr<cv::Vec3f>(y);
      const std::uint8_t* mask = map.fev1_mask.ptr<std::uint8_t>(y);
      const std::uint8_t* near = near_old.ptr<std::uint8_t>(y);
      for (int x = 0; x < image.cols; ++x) {
        if (!mask[x]) continue;
        ++valid;
        const cv::Vec3f& v = row[x];
        if (!near[x] && std::max({v[0], v[1], v[2]}) > transfer.bright_threshold) new_outside += bgr_sum(v).sum();
      }
    }
    out.new_bright_share = old_total > 0 ? new_outside / old_total : (new_outside > 0 ? 1.0 : 0.0);
    if (!std::isfinite(out.new_bright_share) || out.new_bright_share > kRelightMaxNewBrightShare) {
      char text[200];
      std::snprintf(text, sizeof text,
                    "a new light: FEV1 has bright pixels outside the old bright regions (%.1f %% of their flux)",
                    100 * out.new_bright_share);
      return fail(ErrorCode::kUnsupported, text);
    }
    // The new radiance of each region's pixels; a pixel now invalid keeps its old light
    // scaled as its region's.
    std::vector<Eigen::Vector3d> sums(transfer.region_sum.size(), Eigen::Vector3d::Zero());
    std::vector<Eigen::Vector3d> old_valid(transfer.region_sum.size(), Eigen::Vector3d::Zero());
    std::vector<Eigen::Vector3f> now(transfer.region_pixel.size());
    std::vector<std::uint8_t> now_valid(transfer.region_pixel.size(), 0);
    for (std::size_t i = 0; i < transfer.region_pixel.size(); ++i) {
      const int y = static_cast<int>(transfer.region_pixel[i] / static_cast<std::uint32_t>(image.cols));
      const int x = static_cast<int>(transfer.region_pixel[i] % static_cast<std::uint32_t>(image.cols));
      const cv::Vec3f& v = image.at<cv::Vec3f>(y, x);
      if (!map.fev1_mask.at<std::uint8_t>(y, x) || !std::isfinite(v[0] + v[1] + v[2])) continue;
      const std::size_t g = static_cast<std::size_t>(transfer.bright_labels.at<std::int32_t>(y, x) - 1);
      now[i] = bgr_sum(v).cast<float>();
      now_valid[i] = 1;
      sums[g] += now[i].cast<double>();
      old_valid[g] += transfer.region_radiance[i].cast<double>();
    }
    for (std::size_t g = 0; g < sums.size(); ++g) {
      for (int c = 0; c < 3; ++c) out.scales[g][c] = old_valid[g][c] > 0 ? sums[g][c] / old_valid[g][c] : 1.0;
    }
    const double pixel_sr = valid > 0 ? 2 * std::numbers::pi / valid : 0;
    for (std::size_t i = 0; i < transfer.region_pixel.size(); ++i) {
      if (!now_valid[i]) continue;
      const int y = static_cast<int>(transfer.region_pixel[i] / static_cast<std::uint32_t>(image.cols));
      const int x = static_cast<int>(transfer.region_pixel[i] % static_cast<std::uint32_t>(image.cols));
      const std::size_t g = static_cast<std::size_t>(transfer.bright_labels.at<std::int32_t>(y, x) - 1);
      const Eigen::Vector3d predicted = out.scales[g].cwiseProduct(transfer.region_radiance[i].cast<double>());
      residual += pixel_sr * (now[i].cast<double>() - predicted).cwiseAbs().sum();
      light += pixel_sr * now[i].cast<double>().cwiseAbs().sum();
    }
  }
  check_stop(stop);

  // 2. The dim components and the table, along the probes.
  const MapRadianceField field(map, table);
  std::vector<FieldHit> hits(transfer.probe_rays.size());
  std::vector<Eigen::Vector3f> radiance(hits.size());
  field.trace(transfer.probe_rays, hits, radiance);
  check_stop(stop);
  std::vector<Eigen::Vector3d> new_sum(basis.size(), Eigen::Vector3d::Zero()), old_sum = new_sum;
  Eigen::Vector3d all_new = Eigen::Vector3d::Zero(), all_old = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const std::uint16_t k = transfer.probe_component[i];
    if (k == kBrightProbe) continue;
    if (!radiance[i].allFinite()) continue;
    new_sum[k] += radiance[i].cast<double>();
    old_sum[k] += transfer.probe_radiance[i].cast<double>();
    all_new += radiance[i].cast<double>();
    all_old += transfer.probe_radiance[i].cast<double>();
  }
  out.moved_share = moved_point_share(transfer, map);
  if (out.moved_share > kRelightMaxMovedShare) {
    char text[200];
    std::snprintf(text, sizeof text,
                  "the room's surfaces moved: %.1f %% of the new map's stereo points lie more than %.0f %% of their "
                  "distance off the old map's surfaces",
                  100 * out.moved_share, 100 * kRelightMovedDistance);
    return fail(ErrorCode::kUnsupported, text);
  }
  // A component no probe lands in scales as the dim light as a whole.
  Eigen::Vector3d dim_scale = Eigen::Vector3d::Ones();
  for (int c = 0; c < 3; ++c) {
    if (all_old[c] > 0) dim_scale[c] = all_new[c] / all_old[c];
  }
  for (std::size_t k = basis.bright_count(); k < basis.size(); ++k) {
    for (int c = 0; c < 3; ++c) out.scales[k][c] = old_sum[k][c] > 0 ? new_sum[k][c] / old_sum[k][c] : dim_scale[c];
  }
  // Each object's probes cover the sphere.
  const double objects = std::max<double>(1, static_cast<double>(transfer.probe_rays.size()) /
                                                 static_cast<double>(GeodesicDome::node_count(kRelightProbeFrequency)));
  const double probe_sr =
      transfer.probe_rays.empty() ? 0 : 4 * std::numbers::pi * objects / static_cast<double>(transfer.probe_rays.size());
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const std::uint16_t k = transfer.probe_component[i];
    if (k == kBrightProbe || !radiance[i].allFinite()) continue;
    const Eigen::Vector3d predicted = out.scales[k].cwiseProduct(transfer.probe_radiance[i].cast<double>());
    residual += probe_sr * (radiance[i].cast<double>() - predicted).cwiseAbs().sum();
    light += probe_sr * radiance[i].cast<double>().cwiseAbs().sum();
  }
  out.estimated_rel_error = light > 0 ? residual / light : 0;
  for (const Eigen::Vector3d& s : out.scales) {
    if (!s.allFinite()) return fail(ErrorCode::kUnsupported, "the new map's radiance is not finite");
  }
  check_stop(stop);

  // 3. The layers: Σ scale · transfer.
  const int width = transfer.size.width;
  out.layers = Layers::empty(transfer.size);
  transfer.coverage.copyTo(out.layers.coverage);
  for (std::size_t r = 0; r < transfer.objects.rows(); ++r) {
    const Eigen::Vector3d v = transfer.objects.relit(r, out.scales);
    const int y = static_cast<int>(transfer.objects.index[r] / static_cast<std::uint32_t>(width));
    const int x = static_cast<int>(transfer.objects.index[r] % static_cast<std::uint32_t>(width));
    out.layers.object_radiance.at<cv::Vec3f>(y, x) =
        cv::Vec3f(static_cast<float>(v.z()), static_cast<float>(v.y()), static_cast<float>(v.x()));
  }
  E1Grid e1 = transfer.e1_shape;
  e1.values.assign(static_cast<std::size_t>(e1.width) * e1.height, Eigen::Vector3d::Zero());
  for (std::size_t r = 0; r < transfer.e1.rows(); ++r) e1.values[transfer.e1.index[r]] = transfer.e1.relit(r, out.scales);
  const double floor = kMinRelativeE1 * e1.max_coeff();
  // A pixel's ratio is the mean over its table samples, 1 for those nothing blocks:
  // 1 + Σ weight · (ratio - 1) over the samples with a blocked part.
  const TransferRows& blocked = transfer.blocked;
  for (std::size_t r = 0; r < blocked.rows(); ++r) {
    const int y = static_cast<int>(blocked.index[r] / static_cast<std::uint32_t>(width));
    const int x = static_cast<int>(blocked.index[r] % static_cast<std::uint32_t>(width));
    const Eigen::Vector2f& at = blocked.sample_at[r];
    const Eigen::Vector3d ratio = shadow_ratio(e1.at(at.x(), at.y()), blocked.relit(r, out.scales), floor);
    cv::Vec3f& pixel = out.layers.shadow_ratio.at<cv::Vec3f>(y, x);
    const float w = blocked.sample_weight[r];
    for (int c = 0; c < 3; ++c) pixel[c] += w * static_cast<float>(ratio[2 - c] - 1);
  }
  // The pixels the render took as their lattice neighbours' mean, likewise, coarse to
  // fine.
  if (!transfer.lattice_mean.empty()) {
    std::array<std::pair<int, int>, 4> at;
    for (int h = kLatticeStep / 2; h >= 1; h /= 2) {
      for (int y = 0; y < transfer.size.height; ++y) {
        const std::uint8_t* mean = transfer.lattice_mean.ptr<std::uint8_t>(y);
        for (int x = 0; x < width; ++x) {
          if (mean[x] != h) continue;
          const int count = lattice_neighbours(x, y, h, at);
          cv::Mat& plane = transfer.coverage.at<float>(y, x) > 0 ? out.layers.object_radiance : out.layers.shadow_ratio;
          cv::Vec3f sum(0, 0, 0);
          for (int k = 0; k < count; ++k) {
            sum += plane.at<cv::Vec3f>(at[static_cast<std::size_t>(k)].second, at[static_cast<std::size_t>(k)].first);
          }
          plane.at<cv::Vec3f>(y, x) = sum / static_cast<float>(count);
        }
      }
    }
  }
  out.layers.update_bounds();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  module_logger("render")->info(
      "relit {}x{} over {} components in {:.1f} ms: estimated error {:.2f} %, moved {:.2f} %, new bright {:.2f} %",
      transfer.size.width, transfer.size.height, basis.size(), 1000 * out.seconds, 100 * out.estimated_rel_error,
      100 * out.moved_share, 100 * out.new_bright_share);
  return out;
}

}  // namespace

Result<RelightResult> relight(const LightTransfer& transfer, const RadianceMap& map,
                              const std::optional<TablePatch>& table, const std::stop_token& stop) {
  try {
    return relight_checked(transfer, map, table, stop);
  } catch (const Error& e) {
    if (e.code() == ErrorCode::kCancelled) return fail(ErrorCode::kCancelled, e.what());
    throw;
  }
}

}  // namespace omnilux
