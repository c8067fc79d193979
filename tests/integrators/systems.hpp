#pragma once
// Test systems and inputs shared by the integrator tests (arkode_test.cpp, adaptive_test.cpp),
// each with what is known of its solution.

#include <Eigen/Core>
#include <cmath>
#include <random>

#include "integrators/ode.hpp"

namespace test_systems {

using ConstRef = Eigen::Ref<const Eigen::VectorXd>;
using VectorRef = Eigen::Ref<Eigen::VectorXd>;
using MatrixRef = Eigen::Ref<Eigen::MatrixXd>;

/// Two damped pendulums coupled by a torsion spring, the first driven by a torque u (the 4-state
/// model of bench/bench_integrators.cpp):
///   θ1' = ω1,  ω1' = −(g/l) sin θ1 − c ω1 + κ (θ2 − θ1) + u
///   θ2' = ω2,  ω2' = −(g/l) sin θ2 − c ω2 + κ (θ1 − θ2)
/// with g/l = 9.81 1/s², c = 0.2 1/s, κ = 2 1/s². Not stiff: its eigenvalues have |λ| <= 3.8 1/s.
inline integrators::FunctionOde CoupledPendulums() {
  constexpr double kGravityOverLength = 9.81;  // [1/s²]
  constexpr double kDamping = 0.2;             // [1/s]
  constexpr double kSpring = 2.0;              // [1/s²]
  return integrators::FunctionOde(
      4, 1,
      [](double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -kGravityOverLength * std::sin(x[0]) - kDamping * x[1] +
                  kSpring * (x[2] - x[0]) + u[0];
        dxdt[2] = x[3];
        dxdt[3] = -kGravityOverLength * std::sin(x[2]) - kDamping * x[3] + kSpring * (x[0] - x[2]);
      },
      [](double, const ConstRef& x, const ConstRef&, MatrixRef jacobian) {
        jacobian.setZero();
        jacobian(0, 1) = 1.0;
        jacobian(1, 0) = -kGravityOverLength * std::cos(x[0]) - kSpring;
        jacobian(1, 1) = -kDamping;
        jacobian(1, 2) = kSpring;
        jacobian(2, 3) = 1.0;
        jacobian(3, 0) = kSpring;
        jacobian(3, 2) = -kGravityOverLength * std::cos(x[2]) - kSpring;
        jacobian(3, 3) = -kDamping;
      });
}

/// A stiff linear system: a slow state x1' = −x1 + u and a fast one x2' = −a (x2 − x1) that follows
/// it, a = 1e5 1/s; the eigenvalues are −1 and −a [1/s].
inline constexpr double kFastRate = 1e5;  // [1/s]
inline integrators::FunctionOde StiffLinear(bool with_jacobian = true) {
  integrators::FunctionOde::JacobianFunction jacobian;
  if (with_jacobian) {
    jacobian = [](double, const ConstRef&, const ConstRef&, MatrixRef j) {
      j << -1.0, 0.0, kFastRate, -kFastRate;
    };
  }
  return integrators::FunctionOde(
      2, 1,
      [](double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
        dxdt[0] = -x[0] + u[0];
        dxdt[1] = -kFastRate * (x[1] - x[0]);
      },
      jacobian);
}

/// StiffLinear's exact state after `h` [s] from x with the control u held:
///   x1(h) = u + (x1 − u) e^{−h}
///   x2(h) = x2 e^{−ah} + u (1 − e^{−ah}) + (x1 − u) · a/(a − 1) · (e^{−h} − e^{−ah})
inline Eigen::Vector2d StiffLinearStep(const Eigen::Vector2d& x, double u, double h) {
  const double slow = std::exp(-h);
  const double fast = std::exp(-kFastRate * h);
  return {u + (x[0] - u) * slow, x[1] * fast + u * (1.0 - fast) +
                                     (x[0] - u) * kFastRate / (kFastRate - 1.0) * (slow - fast)};
}

/// Robertson's chemical kinetics (Robertson 1966), the classic problem that turns stiff:
///   y1' = −0.04 y1 + 1e4 y2 y3,  y2' = 0.04 y1 − 1e4 y2 y3 − 3e7 y2²,  y3' = 3e7 y2²
/// from (1, 0, 0). At the start the Jacobian's eigenvalues are 0, 0 and −0.04 1/s; once y2 has
/// formed (t ~ 1e-3 s) the fastest decays at ~1e3–1e4 1/s while the solution changes on a scale
/// of seconds. y1 + y2 + y3 = 1 holds exactly.
inline integrators::FunctionOde Robertson() {
  return integrators::FunctionOde(
      3, 0,
      [](double, const ConstRef& y, const ConstRef&, VectorRef dydt) {
        dydt[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
        dydt[1] = 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] * y[1];
        dydt[2] = 3e7 * y[1] * y[1];
      },
      [](double, const ConstRef& y, const ConstRef&, MatrixRef j) {
        j << -0.04, 1e4 * y[2], 1e4 * y[1], 0.04, -1e4 * y[2] - 6e7 * y[1], -1e4 * y[1], 0.0,
            6e7 * y[1], 0.0;
      });
}

/// A new random value in [−amplitude, amplitude] for every sample (a fixed seed): the input that
/// makes every solver restart at every sample.
inline Eigen::MatrixXd RandomControls(Eigen::Index rows, double amplitude, unsigned seed = 42) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> value(-amplitude, amplitude);
  Eigen::MatrixXd controls(rows, 1);
  for (Eigen::Index k = 0; k < rows; ++k) controls(k, 0) = value(generator);
  return controls;
}

}  // namespace test_systems
