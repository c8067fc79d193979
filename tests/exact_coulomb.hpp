#pragma once
// The exact solution of a mass with Coulomb friction under a held force, computed independently
// of the integrators, and a force that makes it both stick and slip: the reference of the event
// location and sliding tests (tests/integrators/switching_test.cpp on an OdeSystem written by
// hand, tests/validation/prediction_test.cpp on a SparseModel through compare's windows and free
// run).

#include <Eigen/Core>
#include <cmath>

namespace test_util {

// The exact solution of the frictional mass without viscous damping under a force held over each
// interval: constant acceleration on each piece, a stop where v reaches 0 while decelerating, and
// sticking while |F| <= μ. Returns x and v at every sample time.
inline Eigen::MatrixXd ExactCoulomb(double mass, double friction, const Eigen::VectorXd& times,
                             const Eigen::VectorXd& force, double x0, double v0) {
  Eigen::MatrixXd out(times.size(), 2);
  double x = x0, v = v0;
  out.row(0) << x, v;
  for (Eigen::Index k = 0; k + 1 < times.size(); ++k) {
    const double f = force[k];
    double remaining = times[k + 1] - times[k];
    while (remaining > 0.0) {
      if (v == 0.0) {
        if (std::abs(f) <= friction) break;  // stuck for the rest of the interval
        const double a = (f - friction * (f > 0 ? 1.0 : -1.0)) / mass;
        x += 0.5 * a * remaining * remaining;
        v = a * remaining;
        break;
      }
      const double direction = v > 0 ? 1.0 : -1.0;
      const double a = (f - friction * direction) / mass;
      if (a * direction < 0.0 && -v / a < remaining) {  // stops inside the interval
        const double tau = -v / a;
        x += v * tau + 0.5 * a * tau * tau;
        v = 0.0;
        remaining -= tau;
        continue;
      }
      x += v * remaining + 0.5 * a * remaining * remaining;
      v += a * remaining;
      break;
    }
    out.row(k + 1) << x, v;
  }
  return out;
}

// A force that spends about half of the samples below the friction level 1 and half above, in
// both directions, held 50 ms at a time.
inline void CoulombDrive(Eigen::VectorXd& times, Eigen::MatrixXd& controls) {
  const int count = 201;
  times = Eigen::VectorXd::LinSpaced(count, 0.0, 10.0);
  controls.resize(count, 1);
  for (int k = 0; k < count; ++k) {
    const double t = times[k];
    controls(k, 0) = 1.8 * std::sin(1.3 * t) + 0.4 * std::sin(5.1 * t);
  }
}

}  // namespace test_util
