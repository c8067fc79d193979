#include "integrators/adaptive.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "erk_run.hpp"
#include "integrators/switching.hpp"
#include "simulation_inputs.hpp"

namespace integrators {
namespace {

constexpr const char* kWhere = "AdaptiveIntegrator::Integrate";

// The median of times[k+1] − times[k] [s] (at least two times): the yardstick of the stiffness
// index at the start, robust to one odd interval at either end of the grid.
double MedianInterval(const Eigen::VectorXd& times) {
  std::vector<double> intervals(static_cast<std::size_t>(times.size() - 1));
  for (Eigen::Index k = 0; k + 1 < times.size(); ++k) {
    intervals[static_cast<std::size_t>(k)] = times[k + 1] - times[k];
  }
  const auto middle = intervals.begin() + static_cast<std::ptrdiff_t>(intervals.size() / 2);
  std::nth_element(intervals.begin(), middle, intervals.end());
  return *middle;
}

// ∂f/∂x at (t, x, u) by forward differences: n + 1 evaluations of f.
Eigen::MatrixXd DifferenceJacobian(const OdeSystem& system, double t, const Eigen::VectorXd& x,
                                   const Eigen::VectorXd& u) {
  const Eigen::Index n = x.size();
  Eigen::VectorXd f0(n), f1(n), shifted = x;
  system.Rhs(t, x, u, f0);
  Eigen::MatrixXd jacobian(n, n);
  const double root_epsilon = std::sqrt(std::numeric_limits<double>::epsilon());
  for (Eigen::Index j = 0; j < n; ++j) {
    const double delta = root_epsilon * std::max(std::abs(x[j]), 1.0);
    shifted[j] = x[j] + delta;
    system.Rhs(t, shifted, u, f1);
    jacobian.col(j) = (f1 - f0) / (shifted[j] - x[j]);  // the step as represented
    shifted[j] = x[j];
  }
  return jacobian;
}

// max |λ| over the eigenvalues of J with Re λ < 0 (0 if none); the infinity norm of J if the
// eigenvalue iteration does not converge; NaN for a non-finite J.
double DecayingSpectralRadius(const Eigen::MatrixXd& jacobian) {
  if (!jacobian.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::EigenSolver<Eigen::MatrixXd> solver(jacobian, /*computeEigenvectors=*/false);
  if (solver.info() != Eigen::Success) return jacobian.cwiseAbs().rowwise().sum().maxCoeff();
  double radius = 0.0;
  for (const std::complex<double>& lambda : solver.eigenvalues()) {
    if (lambda.real() < 0.0) radius = std::max(radius, std::abs(lambda));
  }
  return radius;
}

std::string Time(double t) {
  std::ostringstream text;
  text << std::setprecision(6) << t;
  return text.str();
}

// `head` (samples 0..j) followed by `tail` (samples j..K−1, its first row the state of head's
// last): the states of both, the outcome of the tail, the cost of both.
SimulationResult Join(SimulationResult head, const SimulationResult& tail) {
  const Eigen::Index kept = head.times.size();
  const Eigen::Index added = tail.times.size() - 1;
  head.times.conservativeResize(kept + added);
  head.times.tail(added) = tail.times.tail(added);
  head.states.conservativeResize(kept + added, Eigen::NoChange);
  head.states.bottomRows(added) = tail.states.bottomRows(added);
  head.status = tail.status;
  head.message = tail.message;
  head.time_reached = tail.time_reached;
  head.rhs_evaluations += tail.rhs_evaluations;
  head.steps += tail.steps;
  head.method += "+" + tail.method;
  return head;
}

// The stiffness rule of adaptive.hpp along one run: estimates at samples (counting the evaluations
// of f they take), the check after an ERK interval (rule 2), and the sentences of the reason.
class StiffnessWatch {
 public:
  StiffnessWatch(const OdeSystem& system, const Eigen::VectorXd& times,
                 const Eigen::MatrixXd& controls, const AdaptiveOptions& options)
      : system_(system),
        times_(times),
        controls_(controls),
        options_(options),
        u_(system.control_dim()),
        continuous_control_(options.control_hold == ControlHold::kLinear) {}

  // σ at sample i with state x over `interval` [s], with the control acting from times[i] on.
  StiffnessEstimate Estimate(Eigen::Index i, const Eigen::VectorXd& x, double interval) {
    InterpolateControl(options_.control_hold, times_, controls_, times_[i], cursor_, u_);
    const StiffnessEstimate estimate =
        EstimateStiffness(system_, times_[i], x, u_, interval, options_.use_jacobian);
    rhs_evaluations_ += estimate.rhs_evaluations;
    return estimate;
  }
  bool Stiff(const StiffnessEstimate& e) const {
    return e.stiffness_index > options_.max_stiffness_index;
  }

  // Rule 2, after ERK reached sample i with x in `steps` steps: true to continue with BDF.
  bool TurnedStiff(Eigen::Index i, long steps, const Eigen::VectorXd& x) {
    steps_since_check_ += steps;
    if (steps < 2 || steps_since_check_ < kStepsPerCheck) return false;
    steps_since_check_ = 0;
    const StiffnessEstimate e = Estimate(i, x, times_[i] - times_[i - 1]);
    // Stability-limited: ERK's mean step is at least half the stability limit β/ρ.
    const bool stability_limited = static_cast<double>(steps) <= 2.0 * e.stiffness_index;
    // Not restarted at times[i]: no control, an interpolated one, or a held row that repeats.
    const bool not_restarted =
        controls_.cols() == 0 || continuous_control_ ||
        (i < controls_.rows() && internal::ControlRowsEqual(controls_, i - 1, i));
    if (!stability_limited || !(Stiff(e) || not_restarted)) return false;
    std::ostringstream why;
    why << "stiff at t = " << Time(times_[i]) << ": " << steps
        << " ERK steps in the last sample interval, stability-limited ("
        << Describe(e) << (Stiff(e) ? "" : "; the control does not change here") << ")";
    reason_ = why.str();
    return true;
  }

  // "stiffness index 0.0103 <= 10, spectral radius 3.4 1/s (analytic Jacobian)".
  std::string Describe(const StiffnessEstimate& e) const {
    std::ostringstream text;
    text << std::setprecision(3);
    if (std::isnan(e.stiffness_index)) {
      text << "stiffness unknown: the Jacobian is not finite";
      return text.str();
    }
    text << "stiffness index " << e.stiffness_index << (Stiff(e) ? " > " : " <= ")
         << options_.max_stiffness_index << ", spectral radius " << e.spectral_radius << " 1/s ("
         << (e.analytic_jacobian ? "analytic Jacobian" : "difference quotients") << ")";
    return text.str();
  }
  const std::string& reason() const { return reason_; }
  long rhs_evaluations() const { return rhs_evaluations_; }

 private:
  // At most one check per this many ERK steps: a model whose accuracy needs many steps per
  // sample pays a Jacobian and an n × n eigenvalue problem (~2 µs for n = 4) per 20 steps
  // (~20 µs), a few percent.
  static constexpr long kStepsPerCheck = 20;

  const OdeSystem& system_;
  const Eigen::VectorXd& times_;
  const Eigen::MatrixXd& controls_;
  const AdaptiveOptions& options_;
  Eigen::VectorXd u_;
  Eigen::Index cursor_ = 0;
  bool continuous_control_;
  long steps_since_check_ = 0;
  long rhs_evaluations_ = 0;
  std::string reason_;
};

}  // namespace

void AdaptiveOptions::Validate() const {
  if (method != Method::kAuto && method != Method::kErk && method != Method::kBdf &&
      method != Method::kAdams) {
    internal::ThrowBadOption("AdaptiveOptions::method", static_cast<int>(method),
                             "must be kAuto, kErk, kBdf or kAdams");
  }
  internal::ValidateStepControl("AdaptiveOptions", relative_tolerance, absolute_tolerance,
                                max_steps_per_interval, max_step_size, min_step_relative);
  if (!(max_stiffness_index > 0.0) || !std::isfinite(max_stiffness_index)) {
    internal::ThrowBadOption("AdaptiveOptions::max_stiffness_index", max_stiffness_index,
                             "must be finite and > 0");
  }
}

CvodeOptions AdaptiveOptions::ToCvode(CvodeOptions::Method cvode_method) const {
  CvodeOptions cvode;
  cvode.method = cvode_method;
  cvode.relative_tolerance = relative_tolerance;
  cvode.absolute_tolerance = absolute_tolerance;
  cvode.max_steps_per_interval = max_steps_per_interval;
  cvode.max_step_size = max_step_size;
  cvode.min_step_relative = min_step_relative;
  cvode.use_jacobian = use_jacobian;
  cvode.control_hold = control_hold;
  return cvode;
}

ErkOptions AdaptiveOptions::ToErk() const {
  ErkOptions erk;
  erk.relative_tolerance = relative_tolerance;
  erk.absolute_tolerance = absolute_tolerance;
  erk.max_steps_per_interval = max_steps_per_interval;
  erk.max_step_size = max_step_size;
  erk.min_step_relative = min_step_relative;
  erk.control_hold = control_hold;
  return erk;
}

const char* ToString(AdaptiveOptions::Method method) {
  switch (method) {
    case AdaptiveOptions::Method::kAuto:
      return "auto";
    case AdaptiveOptions::Method::kErk:
      return "erk";
    case AdaptiveOptions::Method::kBdf:
      return "bdf";
    case AdaptiveOptions::Method::kAdams:
      return "adams";
  }
  return "unknown";
}

AdaptiveOptions::Method ParseAdaptiveMethod(std::string_view text) {
  for (const auto method : {AdaptiveOptions::Method::kAuto, AdaptiveOptions::Method::kErk,
                            AdaptiveOptions::Method::kBdf, AdaptiveOptions::Method::kAdams}) {
    if (text == ToString(method)) return method;
  }
  throw std::invalid_argument("'" + std::string(text) + "': expected auto, erk, bdf or adams");
}

StiffnessEstimate EstimateStiffness(const OdeSystem& system, double t, const Eigen::VectorXd& x,
                                    const Eigen::VectorXd& u, double interval, bool use_jacobian) {
  StiffnessEstimate estimate;
  estimate.analytic_jacobian = use_jacobian && system.has_jacobian();
  Eigen::MatrixXd jacobian(x.size(), x.size());
  if (estimate.analytic_jacobian) {
    system.Jacobian(t, x, u, jacobian);
  } else {
    jacobian = DifferenceJacobian(system, t, x, u);
    estimate.rhs_evaluations = x.size() + 1;
  }
  estimate.spectral_radius = DecayingSpectralRadius(jacobian);
  estimate.stiffness_index = estimate.spectral_radius * interval / kErkStabilityBoundary;
  return estimate;
}

AdaptiveIntegrator::AdaptiveIntegrator(const AdaptiveOptions& options) : options_(options) {
  options_.Validate();
}

SimulationResult AdaptiveIntegrator::Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                                               const Eigen::VectorXd& times,
                                               const Eigen::MatrixXd& controls) const {
  internal::CheckSimulationInputs(kWhere, system, x0, times, controls);
  SimulationResult result;
  switch (options_.method) {
    case AdaptiveOptions::Method::kAuto:
      return IntegrateAuto(system, x0, times, controls);
    case AdaptiveOptions::Method::kErk:
      // A system with switching functions gets event location (ERKStep's root finding).
      result = internal::IntegrateErk(system, x0, times, controls, options_.ToErk(), nullptr).result;
      break;
    case AdaptiveOptions::Method::kBdf:
    case AdaptiveOptions::Method::kAdams: {
      const auto method = options_.method == AdaptiveOptions::Method::kBdf
                              ? CvodeOptions::Method::kBdf
                              : CvodeOptions::Method::kAdams;
      result = CvodeIntegrator(options_.ToCvode(method)).Integrate(system, x0, times, controls);
      break;
    }
  }
  result.method_reason = "requested";
  return result;
}

SimulationResult AdaptiveIntegrator::IntegrateAuto(const OdeSystem& system,
                                                   const Eigen::VectorXd& x0,
                                                   const Eigen::VectorXd& times,
                                                   const Eigen::MatrixXd& controls) const {
  if (times.size() == 1) {
    SimulationResult result = internal::IntegrateErk(system, x0, times, controls,
                                                     options_.ToErk(), nullptr).result;
    result.method_reason = "auto: a single sample time, nothing to integrate";
    return result;
  }
  if (system.switch_dim() > 0) {
    // Event location needs CVODE's root finding (integrators/switching.hpp): BDF when stiff,
    // else Adams, CVODE's method for non-stiff problems. The stiffness is that of the field in
    // the modes at the start (differences across a switching surface would see a jump).
    SwitchingModes modes(system);
    Eigen::VectorXd u0(system.control_dim());
    Eigen::Index cursor = 0;
    InterpolateControl(options_.control_hold, times, controls, times[0], cursor, u0);
    modes.Reset(times[0], x0, u0);
    const ModalSystem modal(system, modes);
    StiffnessWatch watch(modal, times, controls, options_);
    const StiffnessEstimate start = watch.Estimate(0, x0, MedianInterval(times));
    const bool stiff = watch.Stiff(start);
    const CvodeIntegrator cvode(
        options_.ToCvode(stiff ? CvodeOptions::Method::kBdf : CvodeOptions::Method::kAdams));
    SimulationResult result = cvode.Integrate(system, x0, times, controls);
    result.rhs_evaluations += watch.rhs_evaluations();
    result.method_reason = "auto: " + std::to_string(system.switch_dim()) +
                           " switching function" + (system.switch_dim() == 1 ? "" : "s") +
                           " (sign/abs terms): CVODE with event location, " +
                           (stiff ? "BDF" : "Adams") + " (" + (stiff ? "stiff" : "not stiff") +
                           " at t = " + Time(times[0]) + ": " + watch.Describe(start) + ")";
    return result;
  }
  StiffnessWatch watch(system, times, controls, options_);
  const StiffnessEstimate start = watch.Estimate(0, x0, MedianInterval(times));
  if (watch.Stiff(start)) {
    SimulationResult result = ContinueWithBdf({}, 0, system, x0, times, controls);
    result.rhs_evaluations += watch.rhs_evaluations();
    result.method_reason = "auto: stiff at t = " + Time(times[0]) + ": " + watch.Describe(start);
    return result;
  }
  const internal::SampleMonitor monitor = [&watch](Eigen::Index i, long steps,
                                                   const Eigen::VectorXd& x) {
    return watch.TurnedStiff(i, steps, x);
  };
  internal::ErkRun run =
      internal::IntegrateErk(system, x0, times, controls, options_.ToErk(), &monitor);
  SimulationResult& erk = run.result;
  const Eigen::Index last = erk.times.size() - 1;
  std::string why;
  Eigen::Index from = last;
  if (run.stopped) {
    why = watch.reason();
  } else if (erk.status == SimulationStatus::kSolverFailure) {
    // The last sample may lie on or past a singularity that ERK stepped onto: BDF repeats it.
    from = std::max<Eigen::Index>(last - 1, 0);
    why = "ERK gave up (" + erk.message.substr(0, erk.message.find(':')) + ") after t = " +
          Time(times[last]) + "; BDF repeats the run from t = " + Time(times[from]);
  } else {
    erk.rhs_evaluations += watch.rhs_evaluations();
    erk.method_reason = "auto: not stiff at t = " + Time(times[0]) + ": " + watch.Describe(start);
    return erk;
  }
  const Eigen::VectorXd x_from = erk.states.row(from).transpose();
  SimulationResult result = ContinueWithBdf(std::move(erk), from, system, x_from, times, controls);
  result.rhs_evaluations += watch.rhs_evaluations();
  result.method_reason = "auto: ERK until t = " + Time(times[from]) + ", then BDF: " + why;
  return result;
}

SimulationResult AdaptiveIntegrator::ContinueWithBdf(SimulationResult head, Eigen::Index from,
                                                     const OdeSystem& system,
                                                     const Eigen::VectorXd& x_from,
                                                     const Eigen::VectorXd& times,
                                                     const Eigen::MatrixXd& controls) const {
  const CvodeIntegrator bdf(options_.ToCvode(CvodeOptions::Method::kBdf));
  if (from == 0) {
    SimulationResult result = bdf.Integrate(system, x_from, times, controls);
    result.rhs_evaluations += head.rhs_evaluations;
    result.steps += head.steps;
    if (head.times.size() > 0) result.method = head.method + "+" + result.method;
    return result;
  }
  const Eigen::Index count = times.size() - from;
  const Eigen::MatrixXd tail_controls =
      controls.cols() == 0 ? Eigen::MatrixXd(count, 0)
                           : Eigen::MatrixXd(controls.bottomRows(controls.rows() - from));
  head.times.conservativeResize(from + 1);
  head.states.conservativeResize(from + 1, Eigen::NoChange);
  return Join(std::move(head), bdf.Integrate(system, x_from, times.tail(count), tail_controls));
}

}  // namespace integrators
