#pragma once
// Test data shared by the validation tests: a scalar map with Coulomb friction whose
// coefficients are known exactly.

#include <random>

#include "sysid/trajectory.hpp"

namespace validation_test {

// x[k+1] = 0.9 x + 0.5 u − friction·sign(x) + noise, 4 episodes of 150 samples, seeded.
inline sysid::Trajectory FrictionMap(double friction, double noise, unsigned seed, int delay = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  sysid::Trajectory data;
  data.source = "inline";
  data.state_names = {"x"};
  data.control_names = {"u"};
  for (int e = 0; e < 4; ++e) {
    sysid::Episode episode;
    episode.id = e;
    const int n = 150;
    episode.t.resize(n);
    episode.x.resize(n, 1);
    episode.u.resize(n, 1);
    for (int k = 0; k < n; ++k) episode.u(k, 0) = uniform(rng);
    double x = 0.0;
    for (int k = 0; k < n; ++k) {
      episode.t[k] = 0.1 * k;
      episode.x(k, 0) = x;
      const double applied = k >= delay ? episode.u(k - delay, 0) : 0.0;
      const double sign = x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0);
      x = 0.9 * x + 0.5 * applied - friction * sign + noise * normal(rng);
    }
    data.episodes.push_back(episode);
  }
  return data;
}

}  // namespace validation_test
