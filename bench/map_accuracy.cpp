#include "bench/map_accuracy.h"

#include <algorithm>
#include <numbers>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "render/light_integrator.h"
#include "render/map_radiance_field.h"
#include "render/reference_irradiance.h"
#include "sim/sim_radiance_field.h"
#include "sim/sim_rig.h"

namespace omnilux::bench {
namespace {

// A lamp corner is seen from a camera when a ray aimed just inside it (kCornerInsetM)
// ends this close to its aim.
constexpr double kCornerVisibleM = 0.01;
constexpr double kCornerInsetM = 0.001;
// A lamp's corner is compared with what surrounds it within this many pixels of C1's
// true image (a background cell of the blob detector, pipeline/map/features.cpp, and more),
// and stands out as a lamp when it is at least this much brighter.
constexpr int kSurroundPx = 20;
constexpr double kLampStandsOut = 2.0;
// Table points of the irradiance error: a grid of offsets from the table's centre
// (metres), inside the lab's 1.6 × 0.9 m top.
const std::vector<double> kTableOffsetsX = {-0.5, 0.0, 0.5};
const std::vector<double> kTableOffsetsY = {-0.3, 0.0, 0.3};
// A table point with something this close straight above it is under a real object on
// the table (a box, a book), which the fisheye looking up cannot see: not used.
constexpr double kTableClearanceM = 0.5;

double luminance(const Eigen::Vector3d& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

// The synthetic room as a radiance field: its analytic hit and radiance.
class SyntheticRoomField : public RadianceField {
 public:
  explicit SyntheticRoomField(std::shared_ptr<const SyntheticRoom> room) : room_(std::move(room)) {}

  void intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const override {
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const double t = room_->hit_distance(rays[i]);
      FieldHit& h = hits[i];
      h = FieldHit{};
      h.direction = rays[i].direction.cast<float>();
      if (!std::isfinite(t)) {
        h.point = (rays[i].origin + rays[i].direction).cast<float>();
        continue;
      }
      h.distance = static_cast<float>(t);
      h.point = rays[i].at(t).cast<float>();
      h.primitive = 0;
    }
  }
  void radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const override {
    for (std::size_t i = 0; i < hits.size(); ++i) {
      if (hits[i].distant()) {
        radiance[i].setZero();
        continue;
      }
      // The hit is in float; the room tells its faces apart to 1e-9 m: snap it back onto
      // the nearest face.
      Eigen::Vector3d p = hits[i].point.cast<double>();
      int axis = 0;
      double face = 0, best = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        for (double f : {room_->min_m[a], room_->max_m[a]}) {
          if (std::abs(p[a] - f) < best) best = std::abs(p[a] - f), axis = a, face = f;
        }
      }
      p[axis] = face;
      const cv::Vec3f bgr = room_->radiance_at(p);
      radiance[i] = Eigen::Vector3f(bgr[2], bgr[1], bgr[0]);
    }
  }

 private:
  std::shared_ptr<const SyntheticRoom> room_;
};

// A field that keeps alive what it refers to.
template <class Field, class Owner>
class OwningField : public Field {
 public:
  OwningField(std::shared_ptr<const Owner> owner, const Owner& referred) : Field(referred), owner_(std::move(owner)) {}

 private:
  std::shared_ptr<const Owner> owner_;
};

// The table points of the grid about `centre` that have nothing close above, and the
// truth's irradiance at each.
void add_table_points(MapTruth& t, const Eigen::Vector3d& centre) {
  for (double x : kTableOffsetsX) {
    for (double y : kTableOffsetsY) {
      const Eigen::Vector3d p = centre + Eigen::Vector3d(x, y, 0);
      const Eigen::Vector3d above = t.hit(Ray{p + kRayOffsetM * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ()});
      if (above.allFinite() && above.z() - p.z() < kTableClearanceM) continue;
      const double e = luminance(reference_irradiance(*t.field, p, Eigen::Vector3d::UnitZ()));
      if (!(e > 0)) continue;  // no light to be relative to
      t.table_points.push_back(p);
      t.table_luminance.push_back(e);
    }
  }
}

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

MapTruth synthetic_map_truth(std::shared_ptr<const SyntheticRoom> room) {
  MapTruth t;
  t.scene = "synthetic_room";
  t.hit = [room](const Ray& ray) { return ray.at(room->hit_distance(ray)); };
  t.field = std::make_shared<SyntheticRoomField>(room);
  t.lamp_corners = room->lamp_corners();
  t.room_min = room->min_m;
  t.room_max = room->max_m;
  add_table_points(t, Eigen::Vector3d::Zero());
  return t;
}

MapTruth sim_map_truth(std::shared_ptr<const SimRig> rig, const FisheyeCamera& cam1, const FisheyeCamera& cam2,
                       double theta_max_rad) {
  const std::shared_ptr<const SimScene> scene(rig, &rig->scene());
  MapTruth t;
  t.scene = scene->options().name;
  t.hit = [scene](const Ray& ray) {
    const RayHit h = scene->geometry().intersect(TraceRay::from(ray));
    return h.hit() ? ray.at(h.t) : Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  };
  t.field = std::make_shared<OwningField<SimRadianceField, SimScene>>(scene, *scene);
  // Within θ_max and not hidden (the box on the lab's table hides part of the ceiling
  // from C2, 5 cm below its top).
  const auto seen = [&](const FisheyeCamera& cam, const Eigen::Vector3d& p) {
    const auto px = cam.project_world(p);
    const auto theta = px ? cam.theta_of_pixel(*px) : std::nullopt;
    if (!theta || *theta > theta_max_rad) return false;
    const Eigen::Vector3d from = cam.pose().position_m;
    const Eigen::Vector3d hit = t.hit(Ray{from, (p - from).normalized()});
    return hit.allFinite() && (hit - p).norm() < kCornerVisibleM;
  };
  // Aimed a millimetre inside the lamp: a ray at the corner itself grazes the edge.
  const auto inside = [](const EmitterTruth& e, const Eigen::Vector3d& corner) {
    const Eigen::Vector3d centre = (e.corners[0] + e.corners[1] + e.corners[2] + e.corners[3]) / 4;
    return Eigen::Vector3d(corner + kCornerInsetM * (centre - corner).normalized());
  };
  // A lamp that C1 sees against a surface brighter than itself (the ceiling a sunlit
  // window lights) is, to any measurement of radiance, part of that surface: its corners
  // are no lamp's to find.
  const cv::Mat& image = rig->fisheye_radiance("C1");
  const auto outshone = [&](const EmitterTruth& e, const Eigen::Vector3d& corner) {
    const auto px = cam1.project_world(corner);
    if (!px) return false;
    const Eigen::Vector3d& normal = e.normal;  // the corners run counter-clockwise about it
    const auto on_lamp = [&](const Eigen::Vector3d& p) {
      if (std::abs((p - e.corners[0]).dot(normal)) > kCornerVisibleM) return false;
      for (int k = 0; k < 4; ++k) {
        const Eigen::Vector3d edge = e.corners[(k + 1) % 4] - e.corners[k];
        if (edge.cross(p - e.corners[k]).dot(normal) < -kCornerVisibleM * edge.norm()) return false;
      }
      return true;
    };
    std::vector<double> lamp, around;
    for (int dy = -kSurroundPx; dy <= kSurroundPx; ++dy) {
      for (int dx = -kSurroundPx; dx <= kSurroundPx; ++dx) {
        const Eigen::Vector2d q = *px + Eigen::Vector2d(dx, dy);
        const int x = static_cast<int>(std::lround(q.x())), y = static_cast<int>(std::lround(q.y()));
        if (x < 0 || y < 0 || x >= image.cols || y >= image.rows) continue;
        const std::optional<Ray> ray = cam1.ray(q);
        if (!ray) continue;
        const Eigen::Vector3d hit = t.hit(*ray);
        if (!hit.allFinite()) continue;
        const cv::Vec3f v = image.at<cv::Vec3f>(y, x);
        (on_lamp(hit) ? lamp : around).push_back(0.2126 * v[2] + 0.7152 * v[1] + 0.0722 * v[0]);  // Rec. 709
      }
    }
    if (lamp.empty() || around.empty()) return false;
    return median(std::move(around)) * kLampStandsOut > median(std::move(lamp));
  };
  for (const EmitterTruth& e : scene->emitters()) {
    if (e.kind != "lamp") continue;
    for (const auto& corner : e.corners) {
      if (!seen(cam1, inside(e, corner)) || !seen(cam2, inside(e, corner))) continue;
      if (outshone(e, corner)) {
        ++t.lamp_corners_outshone;
      } else {
        t.lamp_corners.push_back(corner);
      }
    }
  }
  const RoomOptions& room = scene->options().room;
  t.room_min = Eigen::Vector3d(room.min_m[0], room.min_m[1], room.min_m[2]);
  t.room_max = t.room_min + Eigen::Vector3d(room.size_m[0], room.size_m[1], room.size_m[2]);
  const TableOptions& table = scene->options().table;
  add_table_points(t, Eigen::Vector3d(table.center_m[0], table.center_m[1], 0));
  return t;
}

cv::Mat ideal_capture(const SimRig& rig, const std::string& tag) {
  cv::Mat factor;
  cv::cvtColor(rig.fisheye_factor(tag), factor, cv::COLOR_GRAY2BGR);
  return rig.fisheye_radiance(tag).mul(factor);
}

double merged_scale(const cv::Mat& merged, const cv::Mat& ideal, const FisheyeCamera& camera, double theta_max_rad) {
  std::vector<double> ratio;
  for (int y = 0; y < merged.rows; ++y) {
    for (int x = 0; x < merged.cols; ++x) {
      const auto theta = camera.theta_of_pixel(Eigen::Vector2d(x, y));
      if (!theta || *theta > theta_max_rad) continue;
      const float m = merged.at<cv::Vec3f>(y, x)[1], i = ideal.at<cv::Vec3f>(y, x)[1];
      if (m > 0 && i > 0) ratio.push_back(i / m);
    }
  }
  if (ratio.empty()) throw Error(ErrorCode::kInvalidInput, "bench: the merged FEV1 has no valid pixel");
  return median(std::move(ratio));
}

double table_irradiance_rel(const RadianceMap& map, const MapTruth& truth, double scale) {
  const MapRadianceField field(map);
  double sum_rel = 0;
  for (std::size_t i = 0; i < truth.table_points.size(); ++i) {
    const double e_map = scale * luminance(reference_irradiance(field, truth.table_points[i], Eigen::Vector3d::UnitZ()));
    sum_rel += std::abs(e_map - truth.table_luminance[i]) / truth.table_luminance[i];
  }
  return truth.table_points.empty() ? std::numeric_limits<double>::quiet_NaN()
                                    : sum_rel / static_cast<double>(truth.table_points.size());
}

double clipped_flux_rel(const RadianceMap& map, const cv::Mat& ideal, double scale) {
  double mapped = 0, true_flux = 0;
  for (int y = 0; !map.fev1_clipped.empty() && y < map.fev1_clipped.rows; ++y) {
    const auto* c = map.fev1_clipped.ptr<std::uint8_t>(y);
    const auto* m = map.fev1_radiance.ptr<cv::Vec3f>(y);
    const auto* i = ideal.ptr<cv::Vec3f>(y);
    for (int x = 0; x < map.fev1_clipped.cols; ++x) {
      if (!c[x]) continue;
      mapped += scale * luminance(Eigen::Vector3d(m[x][2], m[x][1], m[x][0]));
      true_flux += luminance(Eigen::Vector3d(i[x][2], i[x][1], i[x][0]));
    }
  }
  return true_flux > 0 ? std::abs(mapped / true_flux - 1) : std::numeric_limits<double>::quiet_NaN();
}

double room_size_rel(const RadianceMap& map, const MapTruth& truth, const Eigen::Vector3d& c1) {
  std::array<std::vector<double>, 6> coord;  // -x, +x, -y, +y, (floor), ceiling
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kStereo) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = map.vertices[map.triangles[t][k]];
      int face = 0;
      double best = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        for (int side = 0; side < 2; ++side) {
          const double d = std::abs(v[a] - (side ? truth.room_max[a] : truth.room_min[a]));
          if (d < best) best = d, face = 2 * a + side;
        }
      }
      coord[face].push_back(v[face / 2]);
    }
  }
  double worst = 0;
  for (int a = 0; a < 2; ++a) {
    const double size = median(coord[2 * a + 1]) - median(coord[2 * a]);
    const double true_size = truth.room_max[a] - truth.room_min[a];
    worst = std::max(worst, std::isfinite(size) ? std::abs(size - true_size) / true_size : 1.0);
  }
  const double height = median(coord[5]) - c1.z();
  const double truth_h = truth.room_max.z() - c1.z();
  return std::max(worst, std::isfinite(height) ? std::abs(height - truth_h) / truth_h : 1.0);
}

LampCornerError lamp_corner_rel(const RadianceMap& map, const MapTruth& truth, const Eigen::Vector3d& c1,
                                const Eigen::Vector3d& c2) {
  const Eigen::Vector3d baseline = (c2 - c1).normalized();
  const double cos_near = std::cos(kNearBaselineDeg * std::numbers::pi / 180.0);
  std::vector<double> lamp;
  LampCornerError e;
  e.worst_off_baseline = std::numeric_limits<double>::quiet_NaN();
  for (const auto& corner : truth.lamp_corners) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& v : map.vertices) best = std::min(best, (v - corner).norm());
    lamp.push_back(best / (corner - c1).norm());
    if (lamp.size() == 1 || lamp.back() > e.worst) {
      e.worst = lamp.back();
      e.worst_corner_m = corner;
    }
    if (std::abs((corner - c1).normalized().dot(baseline)) < cos_near) {
      e.worst_off_baseline = std::isfinite(e.worst_off_baseline) ? std::max(e.worst_off_baseline, lamp.back()) : lamp.back();
    }
  }
  e.corners = static_cast<int>(lamp.size());
  if (lamp.empty()) e.worst = std::numeric_limits<double>::quiet_NaN();
  e.median = median(std::move(lamp));
  return e;
}

}  // namespace omnilux::bench
