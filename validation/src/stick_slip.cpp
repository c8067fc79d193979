#include "validation/stick_slip.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

#include "integrators/cvode.hpp"
#include "integrators/ode.hpp"

namespace validation {
namespace {

// x' = v, m v' = F − F_c sign(v) − c v − F_0, with its switching function g = v.
class Drive final : public integrators::OdeSystem {
 public:
  explicit Drive(const StickSlipOptions& o) : o_(o) {}
  int state_dim() const override { return 2; }
  int control_dim() const override { return 1; }
  void Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dxdt) const override {
    const double s = x[1] > 0.0 ? 1.0 : (x[1] < 0.0 ? -1.0 : 0.0);
    Eigen::VectorXd mode(1);
    mode << s;
    RhsInMode(t, x, u, mode, dxdt);
  }
  bool has_jacobian() const override { return true; }
  void Jacobian(double, const Eigen::Ref<const Eigen::VectorXd>&,
                const Eigen::Ref<const Eigen::VectorXd>&,
                Eigen::Ref<Eigen::MatrixXd> jacobian) const override {
    jacobian << 0.0, 1.0, 0.0, -o_.viscous / o_.mass;
  }
  int switch_dim() const override { return 1; }
  void Switches(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>&,
                Eigen::Ref<Eigen::VectorXd> g) const override {
    g[0] = x[1];
  }
  void SwitchJacobian(double, const Eigen::Ref<const Eigen::VectorXd>&,
                      const Eigen::Ref<const Eigen::VectorXd>&,
                      Eigen::Ref<Eigen::MatrixXd> dg_dx) const override {
    dg_dx << 0.0, 1.0;
  }
  void RhsInMode(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Eigen::Ref<const Eigen::VectorXd>& u,
                 const Eigen::Ref<const Eigen::VectorXd>& mode,
                 Eigen::Ref<Eigen::VectorXd> dxdt) const override {
    dxdt[0] = x[1];
    dxdt[1] = (u[0] - o_.coulomb * mode[0] - o_.viscous * x[1] - o_.load) / o_.mass;
  }

 private:
  StickSlipOptions o_;
};

[[noreturn]] void Bad(const char* field, double value, const char* expected) {
  std::ostringstream message;
  message << "StickSlipOptions::" << field << " = " << value << ": " << expected;
  throw std::invalid_argument(message.str());
}

}  // namespace

void StickSlipOptions::Validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(mass)) Bad("mass", mass, "must be finite and > 0");
  if (!non_negative(coulomb)) Bad("coulomb", coulomb, "must be finite and >= 0");
  if (!non_negative(viscous)) Bad("viscous", viscous, "must be finite and >= 0");
  if (!std::isfinite(load)) Bad("load", load, "must be finite");
  if (!positive(rate)) Bad("rate", rate, "must be finite and > 0");
  if (!positive(duration) || duration * rate < 10.0) {
    Bad("duration", duration, "must be finite and hold at least 10 samples");
  }
  if (!non_negative(force_amplitude)) Bad("force_amplitude", force_amplitude, "must be >= 0");
  if (!positive(min_hold)) Bad("min_hold", min_hold, "must be finite and > 0");
  if (!(max_hold >= min_hold) || !std::isfinite(max_hold)) {
    Bad("max_hold", max_hold, "must be finite and >= min_hold");
  }
  if (!non_negative(quantisation)) Bad("quantisation", quantisation, "must be finite and >= 0");
  if (!(jitter >= 0.0 && jitter <= 0.1)) Bad("jitter", jitter, "must be in [0, 0.1]");
}

sysid::Trajectory SimulateStickSlip(const StickSlipOptions& options,
                                    Eigen::MatrixXd* true_states) {
  options.Validate();
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double dt = 1.0 / options.rate;
  const auto count = static_cast<Eigen::Index>(std::floor(options.duration * options.rate)) + 1;
  Eigen::VectorXd times(count);
  for (Eigen::Index k = 0; k < count; ++k) {
    // Jitter below half a step keeps the times increasing; the bound is far beyond 3σ at the
    // accepted levels.
    const double error = std::clamp(options.jitter * normal(rng), -0.4, 0.4);
    times[k] = (static_cast<double>(k) + (k == 0 ? 0.0 : error)) * dt;
  }
  Eigen::MatrixXd force(count, 1);
  double level = 0.0, until = -1.0;
  for (Eigen::Index k = 0; k < count; ++k) {
    if (times[k] >= until) {
      level = options.force_amplitude * (2.0 * unit(rng) - 1.0);
      until = times[k] + options.min_hold + (options.max_hold - options.min_hold) * unit(rng);
    }
    force(k, 0) = level;
  }
  integrators::CvodeOptions cvode;
  cvode.relative_tolerance = 1e-10;
  cvode.absolute_tolerance = 1e-12;
  const Drive drive(options);
  const integrators::SimulationResult run =
      integrators::CvodeIntegrator(cvode).Integrate(drive, Eigen::Vector2d::Zero(), times, force);
  if (!run.ok()) throw std::runtime_error("SimulateStickSlip: " + run.message);
  if (true_states != nullptr) *true_states = run.states;

  sysid::Trajectory data;
  data.source = "stick-slip drive (simulated)";
  data.state_names = {"x"};
  data.control_names = {"F"};
  sysid::Episode episode;
  episode.t = times;
  episode.x = run.states.col(0);
  if (options.quantisation > 0.0) {
    for (Eigen::Index k = 0; k < count; ++k) {
      episode.x(k, 0) = std::round(episode.x(k, 0) / options.quantisation) * options.quantisation;
    }
  }
  episode.u = force;
  data.episodes.push_back(std::move(episode));
  return data;
}

}  // namespace validation
