#pragma once
// Test data shared by the validation tests: a scalar map with Coulomb friction whose
// coefficients are known exactly.

#include <random>

#include "sysid/fit.hpp"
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

// The discrete fit of `terms` on `data` by least squares (no ridge, threshold 1e-6): for the
// linear model {x, u} that misses the friction, or a model that has it.
inline sysid::SparseModel FitMap(const sysid::Trajectory& data,
                                 const std::vector<std::string>& terms = {"x", "u"}) {
  sysid::FitOptions options;
  options.time = sysid::TimeKind::kDiscrete;
  options.stlsq.threshold = 1e-6;
  options.stlsq.alpha = 0.0;
  return sysid::FitModel(data, sysid::Library::FromStrings(terms), options).model;
}

}  // namespace validation_test
