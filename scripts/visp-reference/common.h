// Shared helpers of the ViSP 3.5 reference programs (CSV output, pose columns).
// Deterministic, single-threaded; see README.md in tests/data/visp for the conventions.
#pragma once

#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpThetaUVector.h>
#include <visp3/core/vpTranslationVector.h>

/// One CSV file: a header, then rows of numbers printed with 17 significant digits.
class CsvWriter
{
public:
  CsvWriter(const std::string &path, const std::vector<std::string> &columns) : ncol_(columns.size())
  {
    f_ = std::fopen(path.c_str(), "w");
    if (!f_)
      throw std::runtime_error("cannot open " + path);
    for (size_t i = 0; i < columns.size(); i++)
      std::fprintf(f_, "%s%s", i ? "," : "", columns[i].c_str());
    std::fprintf(f_, "\n");
  }
  ~CsvWriter()
  {
    if (f_)
      std::fclose(f_);
  }
  CsvWriter(const CsvWriter &) = delete;
  CsvWriter &operator=(const CsvWriter &) = delete;

  /// Writes one row; every value with %.17g (integers print as integers).
  void row(const std::vector<double> &values)
  {
    if (values.size() != ncol_)
      throw std::runtime_error("row has " + std::to_string(values.size()) + " values, header " +
                               std::to_string(ncol_));
    for (size_t i = 0; i < values.size(); i++)
      std::fprintf(f_, "%s%.17g", i ? "," : "", values[i]);
    std::fprintf(f_, "\n");
  }

private:
  std::FILE *f_ = nullptr;
  size_t ncol_;
};

/// Appends translation (m) and theta-u (rad) of M to v.
inline void push_pose(std::vector<double> &v, const vpHomogeneousMatrix &M)
{
  vpTranslationVector t = M.getTranslationVector();
  vpThetaUVector tu(M.getRotationMatrix());
  for (unsigned i = 0; i < 3; i++)
    v.push_back(t[i]);
  for (unsigned i = 0; i < 3; i++)
    v.push_back(tu[i]);
}

/// Appends prefix_tx, _ty, _tz, _tux, _tuy, _tuz to the header.
inline void push_pose_cols(std::vector<std::string> &c, const std::string &prefix)
{
  for (const char *s : {"tx", "ty", "tz", "tux", "tuy", "tuz"})
    c.push_back(prefix + "_" + s);
}

/// ViSP's whole-vector saturation factor (vpRobot::saturateVelocities): min over i of max_i/|v_i| for the
/// components that exceed their bound, 1 when none does.
inline double saturation_scale(const std::vector<double> &v, const std::vector<double> &vmax)
{
  double scale = 1.0;
  for (size_t i = 0; i < v.size(); i++) {
    double a = std::fabs(v[i]);
    if (a > std::fabs(vmax[i])) {
      double s = std::fabs(vmax[i]) / a;
      if (s < scale)
        scale = s;
    }
  }
  return scale;
}
