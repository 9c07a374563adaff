#include "render/method_choice.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "core/log.h"
#include "render/layer_renderer.h"

namespace omnilux {
namespace {

// Table test points: this many around each object's foot, at these multiples of its
// bounding radius from the foot (its shadow from light overhead to light 70° off the
// zenith), none within kTableTestFootRadius radii of any object's foot.
constexpr int kTableTestDirections = 4;
constexpr double kTableTestRadii[] = {1.2, 2.0, 3.0};
constexpr double kTableTestFootRadius = 0.9;
// The mean counts the points either ratio darkens by more than this, as the render
// benchmark's shadow_ratio_mae does: points in full light would dilute it.
constexpr double kTableShadowEpsilon = 0.02;

struct TestPoint {
  Eigen::Vector3d p, n;
};

std::array<TestPoint, 6> test_points(const BoundingSphere& s) {
  std::array<TestPoint, 6> points;
  int k = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {-1, 1}) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign;
      points[k++] = {s.centre + s.radius * n, n};
    }
  }
  return points;
}

// |estimate - reference| against the object's light `scale` (see method_choice.h).
double rel_error(const Eigen::Vector3d& estimate, const Eigen::Vector3d& reference, double scale) {
  if (!(scale > 0)) return 0;  // no light: no error worth counting
  return (estimate - reference).cwiseAbs().maxCoeff() / scale;
}

bool is_matte(const Material& m) { return m.ks == std::array<double, 3>{0, 0, 0}; }

struct Candidate {
  IrradianceMethod method;
  double error = 0;
  double rays = 0;  // per test point
};

// Without a budget: the configured method for every object (SH9 only for matte ones).
MethodChoice fixed_choice(const ObjectScene& objects, const RenderOptions& options) {
  const std::size_t count = objects.objects().size();
  MethodChoice choice;
  choice.methods.assign(count, options.method);
  choice.estimated_rel_error.assign(count, 0.0);
  choice.rays_per_point.assign(count, 0.0);
  choice.dome_frequency = options.dome_frequency;
  std::ostringstream summary;
  summary << method_name(options.method) << " at nu = " << options.dome_frequency << " (no error budget)";
  for (std::size_t k = 0; k < count; ++k) {
    if (options.method != IrradianceMethod::kSh9 || is_matte(objects.objects()[k].material)) continue;
    choice.methods[k] = IrradianceMethod::kUniformDome;
    summary << "; " << objects.objects()[k].name << ": uniform-dome (sh9 is for matte objects)";
  }
  choice.summary = summary.str();
  return choice;
}

// What the candidates are measured against: E at each object's test points by the
// reference integrator, and each object's light scale (the largest max(E)).
struct ObjectTruth {
  std::vector<std::array<Eigen::Vector3d, 6>> irradiance;
  std::vector<double> light;
};

ObjectTruth object_truth(const LightIntegrator& reference, const ObjectScene& objects) {
  const std::size_t count = objects.objects().size();
  ObjectTruth truth{std::vector<std::array<Eigen::Vector3d, 6>>(count), std::vector<double>(count, 0.0)};
  for (std::size_t k = 0; k < count; ++k) {
    const auto points = test_points(objects.bounds(k));
    for (std::size_t i = 0; i < points.size(); ++i) {
      truth.irradiance[k][i] = reference.irradiance_by_method(k, points[i].p, points[i].n, true);
      truth.light[k] = std::max(truth.light[k], truth.irradiance[k][i].maxCoeff());
    }
  }
  return truth;
}

// Every candidate method at dome frequency `nu`, per object, with its error against
// `truth` and its rays per test point.
std::vector<std::vector<Candidate>> measure_candidates(const RadianceField& field, const ObjectScene& objects, int nu,
                                                       const ObjectTruth& truth) {
  const std::size_t count = objects.objects().size();
  const std::array<IrradianceMethod, 4> all = {IrradianceMethod::kSh9, IrradianceMethod::kDistantEnvironment,
                                               IrradianceMethod::kImportance, IrradianceMethod::kUniformDome};
  std::vector<std::vector<Candidate>> out(count);
  for (IrradianceMethod method : all) {
    std::vector<IrradianceMethod> methods(count, method);
    // SH9 only for matte objects: the others are measured with the uniform dome here
    // and their SH9 candidate is skipped.
    for (std::size_t k = 0; k < count; ++k) {
      if (method == IrradianceMethod::kSh9 && !is_matte(objects.objects()[k].material)) {
        methods[k] = IrradianceMethod::kUniformDome;
      }
    }
    const LightIntegrator integrator(field, objects, nu, methods);
    for (std::size_t k = 0; k < count; ++k) {
      if (methods[k] != method) continue;
      Candidate c{method};
      const auto points = test_points(objects.bounds(k));
      std::size_t rays = 0;
      for (std::size_t i = 0; i < points.size(); ++i) {
        c.error = std::max(c.error, rel_error(integrator.irradiance_by_method(k, points[i].p, points[i].n, true, &rays),
                                              truth.irradiance[k][i], truth.light[k]));
      }
      c.rays = static_cast<double>(rays) / points.size();
      out[k].push_back(c);
    }
  }
  return out;
}

// Points on the table plane (z = 0, the board's) around each object's foot, where its
// shadow falls; none under a foot (inside an object: no table to see).
std::vector<Eigen::Vector3d> table_test_points(const ObjectScene& objects) {
  const std::size_t count = objects.objects().size();
  std::vector<Eigen::Vector3d> points;
  for (std::size_t k = 0; k < count; ++k) {
    const BoundingSphere& b = objects.bounds(k);
    if (b.centre.z() <= 0) continue;  // under the table plane: it shadows no table
    for (const double radius : kTableTestRadii) {
      for (int a = 0; a < kTableTestDirections; ++a) {
        const double angle = 2 * std::numbers::pi * a / kTableTestDirections;
        const Eigen::Vector3d p(b.centre.x() + radius * b.radius * std::cos(angle),
                                b.centre.y() + radius * b.radius * std::sin(angle), 0.0);
        bool under = false;
        for (std::size_t j = 0; j < count; ++j) {
          const BoundingSphere& o = objects.bounds(j);
          under |= (p - Eigen::Vector3d(o.centre.x(), o.centre.y(), 0)).norm() < kTableTestFootRadius * o.radius;
        }
        if (!under) points.push_back(p);
      }
    }
  }
  return points;
}

// The shadow ratio E2 / E1 (Eq. 17) on the table at p.
Eigen::Vector3d table_ratio(const LightIntegrator& integrator, const Eigen::Vector3d& p) {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  return shadow_ratio(integrator.table_irradiance(p, up), integrator.blocked_irradiance(p, up), 0);
}

// The mean absolute error of the table's shadow ratio against `truth`, over the points
// where either is in shadow (a single point in a penumbra differs by more between any
// two domes; points in full light would dilute it).
double table_ratio_error(const LightIntegrator& integrator, const std::vector<Eigen::Vector3d>& points,
                         const std::vector<Eigen::Vector3d>& truth) {
  double sum = 0;
  int shadowed = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d r = table_ratio(integrator, points[i]);
    if (std::min(r.minCoeff(), truth[i].minCoeff()) >= 1 - kTableShadowEpsilon) continue;
    sum += (r - truth[i]).cwiseAbs().mean();
    ++shadowed;
  }
  return shadowed > 0 ? sum / shadowed : 0.0;
}

// Per object, the cheapest candidate within the budget when `within`, else the most
// accurate.
std::vector<const Candidate*> pick(const std::vector<std::vector<Candidate>>& candidates, double budget, bool within) {
  std::vector<const Candidate*> best(candidates.size(), nullptr);
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    for (const Candidate& c : candidates[k]) {
      const bool better = within ? c.error <= budget && (!best[k] || c.rays < best[k]->rays)
                                 : !best[k] || c.error < best[k]->error;
      if (better) best[k] = &c;
    }
  }
  return best;
}

}  // namespace

MethodChoice choose_methods(const RadianceField& field, const ObjectScene& objects, const RenderOptions& options) {
  const std::size_t count = objects.objects().size();
  if (options.irradiance_rel_error <= 0 || count == 0) return fixed_choice(objects, options);
  const double budget = options.irradiance_rel_error;
  // The reference: the uniform dome at the finest frequency, or, when the field holds
  // its bright parts as measured patches (the map's FEV1 pixels), importance there: a
  // lamp thinner than the reference dome's spacing would make the dome the one in error.
  const bool measured_patches = field.bright_patches(std::numeric_limits<float>::infinity()).has_value();
  const std::vector<IrradianceMethod> reference_methods(
      count, measured_patches ? IrradianceMethod::kImportance : IrradianceMethod::kUniformDome);
  const LightIntegrator reference(field, objects, kBudgetReferenceFrequency, reference_methods);
  const ObjectTruth truth = object_truth(reference, objects);
  // The table around each object, against the reference's: the dome's frequency sets
  // the table's sum too, so the budget holds it to the same number.
  const std::vector<Eigen::Vector3d> table_points = table_test_points(objects);
  std::vector<Eigen::Vector3d> table_truth;
  for (const Eigen::Vector3d& p : table_points) table_truth.push_back(table_ratio(reference, p));

  std::vector<std::vector<Candidate>> candidates;
  std::vector<const Candidate*> best;
  bool met = false;
  int nu = 0;
  double table_error = 0;
  for (int f : kBudgetFrequencies) {
    nu = f;
    candidates = measure_candidates(field, objects, f, truth);
    met = std::all_of(candidates.begin(), candidates.end(), [&](const std::vector<Candidate>& cs) {
      return std::any_of(cs.begin(), cs.end(), [&](const Candidate& c) { return c.error <= budget; });
    });
    best = pick(candidates, budget, met);
    if (!table_points.empty()) {
      std::vector<IrradianceMethod> methods(count);
      for (std::size_t k = 0; k < count; ++k) methods[k] = best[k]->method;
      table_error = table_ratio_error(LightIntegrator(field, objects, f, methods), table_points, table_truth);
      met = met && table_error <= budget;
    }
    if (met) break;
  }

  MethodChoice choice;
  choice.dome_frequency = nu;
  choice.met = met;
  choice.table_ratio_error = table_error;
  std::ostringstream summary;
  summary << "nu = " << nu << " for a budget of " << budget << (met ? "" : " (NOT met at the finest frequency)") << ":";
  for (std::size_t k = 0; k < count; ++k) {
    choice.methods.push_back(best[k]->method);
    choice.estimated_rel_error.push_back(best[k]->error);
    choice.rays_per_point.push_back(best[k]->rays);
    summary << (k ? ";" : "") << " " << objects.objects()[k].name << ": " << method_name(best[k]->method)
            << " (estimated error " << best[k]->error << ", " << best[k]->rays << " rays per point; candidates";
    for (const Candidate& c : candidates[k]) summary << " " << method_name(c.method) << " " << c.error;
    summary << ")";
  }
  if (!table_points.empty()) summary << "; table: shadow ratio error " << table_error << " (mean)";
  choice.summary = summary.str();
  if (met) {
    module_logger("render")->info("error budget: {}", choice.summary);
  } else {
    module_logger("render")->warn("error budget: {}", choice.summary);
  }
  return choice;
}

}  // namespace omnilux
