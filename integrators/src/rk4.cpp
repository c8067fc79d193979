#include "integrators/rk4.hpp"

#include <cmath>
#include <optional>
#include <sstream>

#include "integrators/switching.hpp"
#include "simulation_inputs.hpp"

namespace integrators {
namespace {

// A ratio interval / max_step within this (relative) of an integer counts as that integer, so
// 0.01 / 0.001 = 10.000000000000002 gives 10 steps, not 11. The step is then longer than
// max_step by at most this fraction.
constexpr double kStepCountSlack = 1e-9;

// More substeps than this in one interval is a mistake in the options (and would overflow long).
constexpr double kMaxSubsteps = 1e15;

// ceil(interval / max_step), at least 1. Throws std::invalid_argument above kMaxSubsteps.
long NumSubsteps(double interval, double max_step, Eigen::Index k) {
  const double ratio = interval / max_step;
  const double count = std::ceil(ratio * (1.0 - kStepCountSlack));
  if (!(count <= kMaxSubsteps)) {
    internal::ThrowInvalid("Rk4Integrator::Integrate", "sample interval ", k, " (", interval,
                           " s) needs ", count, " steps of Rk4Options::max_step = ", max_step,
                           "; at most ", kMaxSubsteps, " are allowed");
  }
  return count < 1.0 ? 1L : static_cast<long>(count);
}

}  // namespace

void Rk4Options::Validate() const {
  constexpr const char* kField = "Rk4Options::max_step";
  if (!(max_step > 0.0)) internal::ThrowBadOption(kField, max_step, "must be > 0");
  if (!std::isfinite(max_step)) internal::ThrowBadOption(kField, max_step, "must be finite");
}

Rk4Integrator::Rk4Integrator(const Rk4Options& options) : options_(options) { options_.Validate(); }

SimulationResult Rk4Integrator::Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                                          const Eigen::VectorXd& times,
                                          const Eigen::MatrixXd& controls) const {
  constexpr const char* kWhere = "Rk4Integrator::Integrate";
  internal::CheckSimulationInputs(kWhere, system, x0, times, controls);
  const Eigen::Index num_times = times.size();
  const int n = system.state_dim();

  SimulationResult result;
  result.method = "rk4";
  result.times = times;
  result.states.resize(num_times, n);
  result.states.row(0) = x0.transpose();
  result.time_reached = times[0];

  // Scratch: the state, Rk4Step's stages and the held control. Nothing is allocated inside the
  // loops.
  Eigen::VectorXd x = x0;
  Eigen::VectorXd work(5 * n);
  Eigen::VectorXd u(system.control_dim());

  // Reports kNonFinite in the step from t, keeping the samples 0..reached-1. stage is 1..4 for a
  // right-hand side k1..k4, 0 for the state after the step.
  auto fail = [&](Eigen::Index reached, double t, int stage) {
    std::ostringstream message;
    message << kWhere << ": ";
    if (stage > 0) {
      message << "the right-hand side (stage k" << stage << ") is not finite";
    } else {
      message << "the state is not finite";
    }
    message << (stage > 0 ? " in" : " after") << " the step from t = " << t;
    result.status = SimulationStatus::kNonFinite;
    result.message = message.str();
    result.time_reached = t;
    result.times.conservativeResize(reached);
    result.states.conservativeResize(reached, n);
    return result;
  };

  const bool linear = options_.control_hold == ControlHold::kLinear && system.control_dim() > 0;
  // Switching functions under a held control: each step with event location
  // (integrators/switching.hpp). Under a linear hold the steps stay plain.
  std::optional<SwitchingModes> modes;
  if (system.switch_dim() > 0 && !linear) modes.emplace(system);
  Eigen::Index cursor = 0;
  for (Eigen::Index k = 0; k + 1 < num_times; ++k) {
    internal::CopyControlRow(controls, k, u);
    if (modes) {
      if (k == 0) {
        modes->Reset(times[0], x, u);
      } else {
        modes->Update(times[k], x, u);
      }
      const double interval = times[k + 1] - times[k];
      const long num_steps = NumSubsteps(interval, options_.max_step, k);
      const double h = interval / static_cast<double>(num_steps);
      for (long j = 0; j < num_steps; ++j) {
        const double t = times[k] + static_cast<double>(j) * h;
        if (!Rk4StepWithEvents(*modes, t, h, x, u) || !x.allFinite()) return fail(k + 1, t, 0);
        ++result.steps;
      }
      result.rhs_evaluations = modes->rhs_evaluations();
      result.time_reached = times[k + 1];
      result.states.row(k + 1) = x.transpose();
      continue;
    }
    const double t_start = times[k];
    const double interval = times[k + 1] - t_start;
    const long num_steps = NumSubsteps(interval, options_.max_step, k);
    const double h = interval / static_cast<double>(num_steps);
    for (long j = 0; j < num_steps; ++j) {
      // t from the interval start, not accumulated, so roundoff does not drift across steps.
      const double t = t_start + static_cast<double>(j) * h;
      // f at the stage's time, with the held row or the linear interpolant at that time.
      const auto rhs = [&](Rk4Stage stage, const double* state, double* dxdt) {
        const double stage_time = stage == Rk4Stage::kStart    ? t
                                  : stage == Rk4Stage::kMiddle ? t + 0.5 * h
                                                               : t + h;
        if (linear) InterpolateControl(ControlHold::kLinear, times, controls, stage_time, cursor, u);
        Eigen::Map<Eigen::VectorXd> derivative(dxdt, n);
        system.Rhs(stage_time, Eigen::Map<const Eigen::VectorXd>(state, n), u, derivative);
        ++result.rhs_evaluations;
        return derivative.allFinite();
      };
      const int failed_stage = Rk4Step(n, h, x.data(), work.data(), rhs);
      if (failed_stage != 0) return fail(k + 1, t, failed_stage);
      if (!x.allFinite()) return fail(k + 1, t, 0);
      ++result.steps;
      result.time_reached = (j + 1 == num_steps) ? times[k + 1] : t + h;
    }
    result.states.row(k + 1) = x.transpose();
  }
  return result;
}

}  // namespace integrators
