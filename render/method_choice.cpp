#include "render/method_choice.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/log.h"

namespace omnilux {
namespace {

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

}  // namespace

MethodChoice choose_methods(const RadianceField& field, const ObjectScene& objects, const RenderOptions& options) {
  const std::size_t count = objects.objects().size();
  MethodChoice choice;
  choice.methods.assign(count, IrradianceMethod::kUniformDome);
  choice.estimated_rel_error.assign(count, 0.0);
  choice.rays_per_point.assign(count, 0.0);
  if (options.irradiance_rel_error <= 0 || count == 0) {
    choice.dome_frequency = options.dome_frequency;
    std::ostringstream summary;
    summary << method_name(options.method) << " at nu = " << options.dome_frequency << " (no error budget)";
    for (std::size_t k = 0; k < count; ++k) {
      const bool sh9_unfit = options.method == IrradianceMethod::kSh9 && !is_matte(objects.objects()[k].material);
      choice.methods[k] = sh9_unfit ? IrradianceMethod::kUniformDome : options.method;
      if (sh9_unfit) summary << "; " << objects.objects()[k].name << ": uniform-dome (sh9 is for matte objects)";
    }
    choice.summary = summary.str();
    return choice;
  }
  const double budget = options.irradiance_rel_error;
  // The reference: the uniform dome at the finest frequency, or, when the field holds
  // its bright parts as measured patches (the map's FEV1 pixels), importance there: a
  // lamp thinner than the reference dome's spacing would make the dome the one in error.
  const bool measured_patches = field.bright_patches(std::numeric_limits<float>::infinity()).has_value();
  const std::vector<IrradianceMethod> reference_methods(
      count, measured_patches ? IrradianceMethod::kImportance : IrradianceMethod::kUniformDome);
  const LightIntegrator reference(field, objects, kBudgetReferenceFrequency, reference_methods);
  std::vector<std::array<Eigen::Vector3d, 6>> truth(count);
  std::vector<double> light(count, 0.0);  // per object: the largest max(E_ref) of its test points
  for (std::size_t k = 0; k < count; ++k) {
    const auto points = test_points(objects.bounds(k));
    for (std::size_t i = 0; i < points.size(); ++i) {
      truth[k][i] = reference.irradiance_by_method(k, points[i].p, points[i].n, true);
      light[k] = std::max(light[k], truth[k][i].maxCoeff());
    }
  }

  const std::array<IrradianceMethod, 4> all = {IrradianceMethod::kSh9, IrradianceMethod::kDistantEnvironment,
                                               IrradianceMethod::kImportance, IrradianceMethod::kUniformDome};
  // Every candidate at one frequency, per object.
  auto measure = [&](int nu) {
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
                                                truth[k][i], light[k]));
        }
        c.rays = static_cast<double>(rays) / points.size();
        out[k].push_back(c);
      }
    }
    return out;
  };

  std::vector<std::vector<Candidate>> candidates;
  bool met = false;
  int nu = 0;
  for (int f : kBudgetFrequencies) {
    nu = f;
    candidates = measure(f);
    met = std::all_of(candidates.begin(), candidates.end(), [&](const std::vector<Candidate>& cs) {
      return std::any_of(cs.begin(), cs.end(), [&](const Candidate& c) { return c.error <= budget; });
    });
    if (met) break;
  }
  choice.dome_frequency = nu;
  choice.met = met;
  std::ostringstream summary;
  summary << "nu = " << nu << " for a budget of " << budget << (met ? "" : " (NOT met at the finest frequency)") << ":";
  for (std::size_t k = 0; k < count; ++k) {
    const std::vector<Candidate>& cs = candidates[k];
    const Candidate* best = nullptr;
    for (const Candidate& c : cs) {
      if (met ? (c.error <= budget && (!best || c.rays < best->rays)) : (!best || c.error < best->error)) best = &c;
    }
    choice.methods[k] = best->method;
    choice.estimated_rel_error[k] = best->error;
    choice.rays_per_point[k] = best->rays;
    summary << (k ? ";" : "") << " " << objects.objects()[k].name << ": " << method_name(best->method)
            << " (estimated error " << best->error << ", " << best->rays << " rays per point; candidates";
    for (const Candidate& c : cs) summary << " " << method_name(c.method) << " " << c.error;
    summary << ")";
  }
  choice.summary = summary.str();
  if (met) {
    module_logger("render")->info("error budget: {}", choice.summary);
  } else {
    module_logger("render")->warn("error budget: {}", choice.summary);
  }
  return choice;
}

}  // namespace omnilux
