#pragma once
// Classic fixed-step fourth-order Runge-Kutta: the step itself (Rk4Step, a template on the scalar
// type, so that the same arithmetic serves doubles and automatic-differentiation types) and the
// Integrator that steps an OdeSystem over a grid of sample times with it.

#include "integrators/ode.hpp"

namespace integrators {

/// Where in a step of length h a stage derivative of Rk4Step is evaluated: at its start t (k1),
/// its middle t + h/2 (k2 and k3) or its end t + h (k4). A caller whose right-hand side depends
/// on time or on an interpolated control picks the time or the control by it.
enum class Rk4Stage { kStart, kMiddle, kEnd };

/// One classic fourth-order Runge-Kutta step of dx/dt = f(t, x) of length h [s], in place:
///   k1 = f(t, x),               k2 = f(t + h/2, x + (h/2)·k1),
///   k3 = f(t + h/2, x + (h/2)·k2),  k4 = f(t + h, x + h·k3),
///   x ← x + (h/6)·(k1 + 2·k2 + 2·k3 + k4)
/// (local error O(h⁵), global error O(h⁴)). Every implementation of a fixed RK4 step in this
/// project calls this one, so that all of them round identically.
///
/// T is the scalar: double, or an automatic-differentiation type such as ceres::Jet (it needs
/// T + T, double·T and assignment). `x` holds the n states; `work` holds 5·n scalars (the four
/// stages and the stage argument) and must not overlap x. `rhs(Rk4Stage stage, const T* state,
/// T* dxdt)` writes the n derivatives at `state` and the stage's time, and returns true, or
/// false to abandon the step (for instance at a non-finite derivative). No allocation.
///
/// Returns 0 when the step was taken, else the stage (1 for k1 ... 4 for k4) whose rhs returned
/// false; x is then unchanged.
template <typename T, typename Rhs>
int Rk4Step(int n, double h, T* x, T* work, Rhs&& rhs) {
  T* const k1 = work;
  T* const k2 = k1 + n;
  T* const k3 = k2 + n;
  T* const k4 = k3 + n;
  T* const stage = k4 + n;
  const T* const start = x;
  if (!rhs(Rk4Stage::kStart, start, k1)) return 1;
  for (int j = 0; j < n; ++j) stage[j] = x[j] + (0.5 * h) * k1[j];
  if (!rhs(Rk4Stage::kMiddle, static_cast<const T*>(stage), k2)) return 2;
  for (int j = 0; j < n; ++j) stage[j] = x[j] + (0.5 * h) * k2[j];
  if (!rhs(Rk4Stage::kMiddle, static_cast<const T*>(stage), k3)) return 3;
  for (int j = 0; j < n; ++j) stage[j] = x[j] + h * k3[j];
  if (!rhs(Rk4Stage::kEnd, static_cast<const T*>(stage), k4)) return 4;
  for (int j = 0; j < n; ++j) {
    x[j] = x[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
  }
  return 0;
}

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

/// Rk4Step over each sample interval, x_{j+1} = x_j + h/6 (k1 + 2k2 + 2k3 + k4), global error
/// O(h^4). Reports kNonFinite as soon as a stage or the state is not finite.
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
