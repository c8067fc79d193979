#pragma once
// Classic fixed-step fourth-order Runge-Kutta behind the Integrator interface.

#include "integrators/ode.hpp"

namespace integrators {

/// Options of the fixed-step RK4 integrator.
struct Rk4Options {
  /// Largest step [s]. Each sample interval is split into ceil(interval / max_step) equal steps,
  /// so steps never straddle a control change. > 0.
  double max_step = 1e-3;
  /// The control between samples: held (default) or linearly interpolated at each stage time.
  ControlHold control_hold = ControlHold::kZeroOrder;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

/// x_{j+1} = x_j + h/6 (k1 + 2k2 + 2k3 + k4), global error O(h^4). Reports kNonFinite as soon as a
/// stage or the state is not finite.
class Rk4Integrator final : public Integrator {
 public:
  explicit Rk4Integrator(const Rk4Options& options = {});
  SimulationResult Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                             const Eigen::VectorXd& times,
                             const Eigen::MatrixXd& controls) const override;
  const Rk4Options& options() const { return options_; }

 private:
  Rk4Options options_;
};

}  // namespace integrators
