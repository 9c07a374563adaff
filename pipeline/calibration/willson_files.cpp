#include "pipeline/calibration/willson_files.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

namespace omnilux {
namespace {

// The whitespace-separated numbers of `line`; false when a word is not a number.
bool parse_numbers(const std::string& line, std::vector<double>& out) {
  out.clear();
  std::istringstream in(line);
  std::string word;
  while (in >> word) {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(word, &used);
    } catch (const std::exception&) {
      return false;
    }
    if (used != word.size() || !std::isfinite(value)) return false;
    out.push_back(value);
  }
  return true;
}

}  // namespace

Result<CalibrationPoints> load_willson_points(const std::string& path) {
  std::ifstream in(path);
  if (!in) return fail(ErrorCode::kNotFound, path + ": cannot open");
  CalibrationPoints points;
  std::string line;
  std::vector<double> v;
  for (int number = 1; std::getline(in, line); ++number) {
    if (!parse_numbers(line, v) || (!v.empty() && v.size() != 5)) {
      return fail(ErrorCode::kInvalidInput,
                  path + ":" + std::to_string(number) + ": expected five numbers 'xw yw zw Xf Yf'");
    }
    if (v.empty()) continue;
    points.push_back({{v[0], v[1], v[2]}, {v[3], v[4]}});
  }
  if (points.empty()) return fail(ErrorCode::kInvalidInput, path + ": no points");
  return points;
}

Result<TsaiCamera> load_willson_camera(const std::string& path) {
  std::ifstream in(path);
  if (!in) return fail(ErrorCode::kNotFound, path + ": cannot open");
  std::vector<double> values, v;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (!parse_numbers(line, v)) {
      if (!values.empty()) {
        return fail(ErrorCode::kInvalidInput, path + ":" + std::to_string(number) + ": expected a number");
      }
      continue;  // a title line before the numbers
    }
    values.insert(values.end(), v.begin(), v.end());
  }
  if (values.size() != 19) {
    return fail(ErrorCode::kInvalidInput,
                path + ": expected 19 numbers (Ncx Nfx dx dy dpx dpy Cx Cy sx f kappa1 Tx Ty Tz Rx Ry Rz p1 p2), found " +
                    std::to_string(values.size()));
  }
  TsaiCamera camera;
  TsaiIntrinsics& k = camera.intrinsics;
  k.ncx = values[0];
  k.nfx = values[1];
  k.dx = values[2];
  k.dy = values[3];
  k.dpx = values[4];
  k.dpy = values[5];
  k.cx = values[6];
  k.cy = values[7];
  k.sx = values[8];
  k.f = values[9];
  k.kappa1 = values[10];
  camera.T = {values[11], values[12], values[13]};
  camera.R = rotation_from_rpy({values[14], values[15], values[16]});
  if (const Problems problems = k.validate(); !problems.empty()) {
    return fail(ErrorCode::kInvalidInput, path + ": " + problems.front().field + ": " + problems.front().message);
  }
  return camera;
}

}  // namespace omnilux
