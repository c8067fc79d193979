#pragma once
// Checks and small helpers shared by the integrators' .cpp files (not installed, not public).

#include <Eigen/Core>
#include <sstream>
#include <stdexcept>
#include <string>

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

/// The checks the options of every adaptive integrator share, each message naming the field as
/// "<type>::<field>" (type "CvodeOptions": "CvodeOptions::relative_tolerance = -1; must be > 0"):
/// finite tolerances > 0, max_steps_per_interval > 0, max_step_size >= 0, min_step_relative in
/// [0, 1). Throws std::invalid_argument at the first that fails.
void ValidateStepControl(const std::string& type, double relative_tolerance,
                         double absolute_tolerance, long max_steps_per_interval,
                         double max_step_size, double min_step_relative);

/// min_k (times[k+1] − times[k]) [s]; +inf for a single time.
double ShortestInterval(const Eigen::VectorXd& times);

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

/// The result of a simulation before it starts: `method`, all of `times` (rows are cut back on a
/// failure), the states K × n with row 0 = x0, time_reached = times[0].
inline SimulationResult StartResult(const char* method, const Eigen::VectorXd& times,
                                    const Eigen::VectorXd& x0) {
  SimulationResult result;
  result.method = method;
  result.times = times;
  result.states.resize(times.size(), x0.size());
  result.states.row(0) = x0.transpose();
  result.time_reached = times[0];
  return result;
}

/// The last sample of the run that starts at sample k: the control rows k .. end−1 are equal, so
/// the solver runs from times[k] to times[end] without a restart. With a continuous (linearly
/// interpolated) control the run is the whole rest of the grid.
inline Eigen::Index RunEnd(const Eigen::MatrixXd& controls, bool continuous_control, Eigen::Index k,
                           Eigen::Index num_times) {
  if (continuous_control) return num_times - 1;
  Eigen::Index end = k + 1;
  while (end + 1 < num_times && ControlRowsEqual(controls, k, end)) ++end;
  return end;
}

}  // namespace integrators::internal
