#include "integrators/ode.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "simulation_inputs.hpp"

namespace integrators {

void OdeSystem::Jacobian(double /*t*/, const Eigen::Ref<const Eigen::VectorXd>& /*x*/,
                         const Eigen::Ref<const Eigen::VectorXd>& /*u*/,
                         Eigen::Ref<Eigen::MatrixXd> /*jacobian*/) const {
  throw std::logic_error(
      "OdeSystem::Jacobian: this system has no analytic Jacobian (has_jacobian() is false); "
      "override both Jacobian() and has_jacobian()");
}

void OdeSystem::Switches(double /*t*/, const Eigen::Ref<const Eigen::VectorXd>& /*x*/,
                         const Eigen::Ref<const Eigen::VectorXd>& /*u*/,
                         Eigen::Ref<Eigen::VectorXd> /*g*/) const {
  throw std::logic_error(
      "OdeSystem::Switches: this system declares no switching functions (switch_dim() is 0)");
}

void OdeSystem::SwitchJacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                               const Eigen::Ref<const Eigen::VectorXd>& u,
                               Eigen::Ref<Eigen::MatrixXd> dg_dx) const {
  const int q = switch_dim();
  Eigen::VectorXd g0(q), g1(q);
  Eigen::VectorXd shifted = x;
  Switches(t, x, u, g0);
  const double root_epsilon = std::sqrt(std::numeric_limits<double>::epsilon());
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    const double delta = root_epsilon * std::max(std::abs(x[j]), 1.0);
    shifted[j] = x[j] + delta;
    Switches(t, shifted, u, g1);
    dg_dx.col(j) = (g1 - g0) / (shifted[j] - x[j]);
    shifted[j] = x[j];
  }
}

void OdeSystem::RhsInMode(double /*t*/, const Eigen::Ref<const Eigen::VectorXd>& /*x*/,
                          const Eigen::Ref<const Eigen::VectorXd>& /*u*/,
                          const Eigen::Ref<const Eigen::VectorXd>& /*mode*/,
                          Eigen::Ref<Eigen::VectorXd> /*dxdt*/) const {
  throw std::logic_error(
      "OdeSystem::RhsInMode: this system declares no switching functions (switch_dim() is 0)");
}

void OdeSystem::JacobianInMode(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                               const Eigen::Ref<const Eigen::VectorXd>& u,
                               const Eigen::Ref<const Eigen::VectorXd>& /*mode*/,
                               Eigen::Ref<Eigen::MatrixXd> jacobian) const {
  Jacobian(t, x, u, jacobian);
}

FunctionOde::FunctionOde(int state_dim, int control_dim, RhsFunction rhs, JacobianFunction jacobian)
    : state_dim_(state_dim),
      control_dim_(control_dim),
      rhs_(std::move(rhs)),
      jacobian_(std::move(jacobian)) {
  if (state_dim < 1)
    internal::ThrowInvalid("FunctionOde", "state_dim = ", state_dim, "; must be >= 1");
  if (control_dim < 0) {
    internal::ThrowInvalid("FunctionOde", "control_dim = ", control_dim, "; must be >= 0");
  }
  if (!rhs_) internal::ThrowInvalid("FunctionOde", "rhs is empty; a callable is required");
}

void FunctionOde::Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                      const Eigen::Ref<const Eigen::VectorXd>& u,
                      Eigen::Ref<Eigen::VectorXd> dxdt) const {
  rhs_(t, x, u, dxdt);
}

void FunctionOde::Jacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                           const Eigen::Ref<const Eigen::VectorXd>& u,
                           Eigen::Ref<Eigen::MatrixXd> jacobian) const {
  if (!jacobian_) return OdeSystem::Jacobian(t, x, u, jacobian);  // throws: none was given
  jacobian_(t, x, u, jacobian);
}

const char* ToString(SimulationStatus status) {
  switch (status) {
    case SimulationStatus::kSuccess:
      return "success";
    case SimulationStatus::kSolverFailure:
      return "solver failure";
    case SimulationStatus::kNonFinite:
      return "non-finite";
  }
  return "unknown";
}

std::ostream& operator<<(std::ostream& os, SimulationStatus status) {
  return os << ToString(status);
}

SimulationResult IterateMap(const DiscreteMap& map, const Eigen::VectorXd& x0,
                            const Eigen::MatrixXd& controls, long steps, double dt) {
  // Check the inputs.
  constexpr const char* kWhere = "IterateMap";
  const int n = map.state_dim();
  const int m = map.control_dim();
  if (n < 1) internal::ThrowInvalid(kWhere, "map.state_dim() = ", n, "; must be >= 1");
  if (m < 0) internal::ThrowInvalid(kWhere, "map.control_dim() = ", m, "; must be >= 0");
  if (steps < 0) internal::ThrowInvalid(kWhere, "steps = ", steps, "; must be >= 0");
  if (!(dt > 0.0) || !std::isfinite(dt)) {
    internal::ThrowInvalid(kWhere, "dt = ", dt, "; must be finite and > 0");
  }
  if (x0.size() != n) {
    internal::ThrowInvalid(kWhere, "x0 has ", x0.size(), " entries but the map has ", n, " states");
  }
  if (!x0.allFinite()) {
    internal::ThrowInvalid(kWhere, "x0 is not finite; every initial state must be a number");
  }
  internal::CheckControls(kWhere, m, controls, steps);

  // Iterate into two scratch vectors (x_next never aliases x) and copy each state into its row.
  SimulationResult result;
  result.method = "map";
  result.times.resize(steps + 1);
  for (long k = 0; k <= steps; ++k) result.times[k] = static_cast<double>(k) * dt;
  result.states.resize(steps + 1, n);
  result.states.row(0) = x0.transpose();
  Eigen::VectorXd x = x0;
  Eigen::VectorXd x_next(n);
  Eigen::VectorXd u(m);
  for (long k = 0; k < steps; ++k) {
    internal::CopyControlRow(controls, k, u);
    map.Step(k, x, u, x_next);
    if (!x_next.allFinite()) {
      std::ostringstream message;
      message << "IterateMap: the state at step " << k + 1 << " (t = " << result.times[k + 1]
              << ") is not finite";
      result.status = SimulationStatus::kNonFinite;
      result.message = message.str();
      result.times.conservativeResize(k + 1);
      result.states.conservativeResize(k + 1, n);
      result.time_reached = result.times[k];
      result.steps = k;
      return result;
    }
    result.states.row(k + 1) = x_next.transpose();
    x.swap(x_next);
  }
  result.time_reached = result.times[steps];
  result.steps = steps;
  return result;
}

namespace internal {

void CheckControls(const char* caller, int control_dim, const Eigen::MatrixXd& controls,
                   Eigen::Index min_rows) {
  if (control_dim == 0 && controls.cols() == 0) return;  // autonomous: any K × 0 matrix will do
  if (controls.cols() != control_dim) {
    ThrowInvalid(caller, "controls has ", controls.cols(), " columns but the system has ",
                 control_dim, " control inputs; pass one column per input");
  }
  if (controls.rows() < min_rows) {
    ThrowInvalid(caller, "controls has ", controls.rows(), " rows but at least ", min_rows,
                 " are needed (one per sample interval)");
  }
  for (Eigen::Index j = 0; j < controls.cols(); ++j) {
    for (Eigen::Index i = 0; i < min_rows; ++i) {
      if (!std::isfinite(controls(i, j))) {
        ThrowInvalid(caller, "controls(", i, ", ", j, ") = ", controls(i, j),
                     "; every control must be finite");
      }
    }
  }
}

void ValidateStepControl(const std::string& type, double relative_tolerance,
                         double absolute_tolerance, long max_steps_per_interval,
                         double max_step_size, double min_step_relative) {
  const auto field = [&type](const char* name) { return type + "::" + name; };
  const auto check_tolerance = [&field](const char* name, double value) {
    if (!(value > 0.0)) ThrowBadOption(field(name).c_str(), value, "must be > 0");
    if (!std::isfinite(value)) ThrowBadOption(field(name).c_str(), value, "must be finite");
  };
  check_tolerance("relative_tolerance", relative_tolerance);
  check_tolerance("absolute_tolerance", absolute_tolerance);
  if (max_steps_per_interval <= 0) {
    ThrowBadOption(field("max_steps_per_interval").c_str(), max_steps_per_interval, "must be > 0");
  }
  if (!(max_step_size >= 0.0)) {
    ThrowBadOption(field("max_step_size").c_str(), max_step_size,
                   "must be >= 0 (0 means no limit)");
  }
  if (!(min_step_relative >= 0.0 && min_step_relative < 1.0)) {
    ThrowBadOption(field("min_step_relative").c_str(), min_step_relative,
                   "must be in [0, 1) (0 means no bound)");
  }
}

double ShortestInterval(const Eigen::VectorXd& times) {
  double shortest = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 1; i < times.size(); ++i) {
    shortest = std::min(shortest, times[i] - times[i - 1]);
  }
  return shortest;
}

void CheckSimulationInputs(const char* caller, const OdeSystem& system, const Eigen::VectorXd& x0,
                           const Eigen::VectorXd& times, const Eigen::MatrixXd& controls) {
  const int n = system.state_dim();
  const int m = system.control_dim();
  if (n < 1) ThrowInvalid(caller, "system.state_dim() = ", n, "; must be >= 1");
  if (m < 0) ThrowInvalid(caller, "system.control_dim() = ", m, "; must be >= 0");
  if (x0.size() != n) {
    ThrowInvalid(caller, "x0 has ", x0.size(), " entries but the system has ", n, " states");
  }
  if (!x0.allFinite()) {
    ThrowInvalid(caller, "x0 is not finite; every initial state must be a number");
  }
  if (times.size() == 0) {
    ThrowInvalid(caller, "times is empty; at least one sample time (the initial time) is needed");
  }
  for (Eigen::Index k = 0; k < times.size(); ++k) {
    if (!std::isfinite(times[k]))
      ThrowInvalid(caller, "times[", k, "] = ", times[k], "; must be finite");
    if (k > 0 && !(times[k] > times[k - 1])) {
      ThrowInvalid(caller, "times[", k, "] = ", times[k], " is not greater than times[", k - 1,
                   "] = ", times[k - 1], "; times must be strictly increasing");
    }
  }
  CheckControls(caller, m, controls, times.size() - 1);
}

}  // namespace internal
const char* ToString(ControlHold hold) {
  return hold == ControlHold::kZeroOrder ? "zoh" : "linear";
}

ControlHold ParseControlHold(std::string_view text) {
  if (text == ToString(ControlHold::kZeroOrder)) return ControlHold::kZeroOrder;
  if (text == ToString(ControlHold::kLinear)) return ControlHold::kLinear;
  throw std::invalid_argument("'" + std::string(text) + "': expected zoh or linear");
}

void InterpolateControl(ControlHold hold, const Eigen::VectorXd& times,
                        const Eigen::MatrixXd& controls, double t, Eigen::Index& cursor,
                        Eigen::Ref<Eigen::VectorXd> u) {
  if (u.size() == 0) return;
  const Eigen::Index rows = std::min<Eigen::Index>(controls.rows(), times.size());
  if (rows <= 1) {
    u = controls.row(0).transpose();
    return;
  }
  // Move the cursor to the interval holding t (CVODE and RK4 ask for nearby times in order).
  if (cursor < 0 || cursor >= rows) cursor = 0;
  while (cursor + 1 < rows && t >= times[cursor + 1]) ++cursor;
  while (cursor > 0 && t < times[cursor]) --cursor;
  if (hold == ControlHold::kZeroOrder || cursor + 1 >= rows || t <= times[cursor]) {
    u = controls.row(cursor).transpose();
    return;
  }
  const double w = (t - times[cursor]) / (times[cursor + 1] - times[cursor]);
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    u[i] = controls(cursor, i) + w * (controls(cursor + 1, i) - controls(cursor, i));
  }
}

}  // namespace integrators
