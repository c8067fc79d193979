#pragma once
// Checks and small helpers shared by the integrators' .cpp files (not installed, not public).

#include <Eigen/Core>
#include <sstream>
#include <stdexcept>

#include "integrators/ode.hpp"

namespace integrators::internal {

/// Throws std::invalid_argument with the message  "<where>: <parts...>".
template <typename... Parts>
[[noreturn]] void ThrowInvalid(const char* where, const Parts&... parts) {
  std::ostringstream message;  // GCC 12 has no <format>
  message << where << ": ";
  (message << ... << parts);
  throw std::invalid_argument(message.str());
}

/// Throws std::invalid_argument reading  "<field> = <value>; <requirement>", as Validate() does:
/// "CvodeOptions::relative_tolerance = -1; must be > 0".
template <typename Value>
[[noreturn]] void ThrowBadOption(const char* field, const Value& value, const char* requirement) {
  std::ostringstream message;
  message << field << " = " << value << "; " << requirement;
  throw std::invalid_argument(message.str());
}

/// Throws std::invalid_argument, prefixed by `caller` (e.g. "CvodeIntegrator::Integrate"), unless:
/// the system has n ≥ 1 states and m ≥ 0 inputs; x0 has n finite entries; `times` is non-empty,
/// finite and strictly increasing; `controls` has m columns, at least K − 1 rows and finite
/// entries. For m = 0 any K × 0 matrix is accepted, including an empty one.
void CheckSimulationInputs(const char* caller, const OdeSystem& system, const Eigen::VectorXd& x0,
                           const Eigen::VectorXd& times, const Eigen::MatrixXd& controls);

/// Throws std::invalid_argument, prefixed by `caller`, unless `controls` has `control_dim`
/// columns, at least `min_rows` rows and only finite entries (no rows are needed when
/// control_dim = 0).
void CheckControls(const char* caller, int control_dim, const Eigen::MatrixXd& controls,
                   Eigen::Index min_rows);

/// Copies row `row` of `controls` into the contiguous `u` (size m, already allocated): a row of a
/// column-major matrix is strided, and binding it to Ref<const VectorXd> would allocate a copy.
inline void CopyControlRow(const Eigen::MatrixXd& controls, Eigen::Index row, Eigen::VectorXd& u) {
  if (u.size() > 0) u = controls.row(row).transpose();
}

/// True when rows `a` and `b` of `controls` are identical (always true when m = 0).
inline bool ControlRowsEqual(const Eigen::MatrixXd& controls, Eigen::Index a, Eigen::Index b) {
  return controls.cols() == 0 || (controls.row(a).array() == controls.row(b).array()).all();
}

}  // namespace integrators::internal
