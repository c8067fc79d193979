#pragma once
// Recordings with known coefficients for the noise tests (noise_test, weak_test, derivative_test):
// Lorenz and a forced damped oscillator, integrated by fine-step RK4, with Gaussian measurement
// noise of a given fraction of each state's standard deviation.
#include <Eigen/Core>
#include <cmath>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "integrators/ode.hpp"
#include "integrators/rk4.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"

namespace noisy_systems {

struct TrueTerm {
  std::string term;
  int state;
  double value;
};

// Lorenz (σ = 10, ρ = 28, β = 8/3): two trajectories from (−8, 7, 27) and (2, −3, 15), 0 ≤ t ≤ 10
// sampled every 0.002 s (5001 samples each), RK4 with 8 steps per sample (error ~1e-9).
inline integrators::FunctionOde LorenzOde() {
  return integrators::FunctionOde(
      3, 0,
      [](double, const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>&,
         Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = 10.0 * (x[1] - x[0]);
        dxdt[1] = x[0] * (28.0 - x[2]) - x[1];
        dxdt[2] = x[0] * x[1] - 8.0 / 3.0 * x[2];
      });
}

inline sysid::Trajectory Lorenz() {
  const integrators::FunctionOde lorenz = LorenzOde();
  sysid::Trajectory trajectory;
  trajectory.source = "lorenz";
  trajectory.state_names = {"x", "y", "z"};
  const int samples = 5001;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(samples, 0.0, 10.0);
  integrators::Rk4Options rk4;
  rk4.max_step = 0.002 / 8.0;
  for (const Eigen::Vector3d& x0 : {Eigen::Vector3d(-8.0, 7.0, 27.0), Eigen::Vector3d(2.0, -3.0, 15.0)}) {
    const integrators::SimulationResult run =
        integrators::Rk4Integrator(rk4).Integrate(lorenz, x0, times, Eigen::MatrixXd(samples, 0));
    sysid::Episode e;
    e.t = run.times;
    e.x = run.states;
    e.u.resize(samples, 0);
    e.id = static_cast<double>(trajectory.episodes.size());
    trajectory.episodes.push_back(std::move(e));
  }
  return trajectory;
}

inline std::vector<TrueTerm> LorenzTruth() {
  return {{"x", 0, -10.0}, {"y", 0, 10.0},        {"x", 1, 28.0},      {"y", 1, -1.0},
          {"x*z", 1, -1.0}, {"z", 2, -8.0 / 3.0}, {"x*y", 2, 1.0}};
}

// x' = v, v' = −4x − 0.5v + 2u: a damped oscillator (ω₀ = 2 rad/s, ζ = 0.125) under a force u held
// for 0.25 s at levels drawn uniformly from [−1, 1] (seeded), two episodes of 20 s sampled every
// 0.01 s, RK4 with 10 steps per sample, the control held over each sample interval.
inline sysid::Trajectory ForcedOscillator() {
  const integrators::FunctionOde oscillator(
      2, 1,
      [](double, const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
         Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -4.0 * x[0] - 0.5 * x[1] + 2.0 * u[0];
      });
  sysid::Trajectory trajectory;
  trajectory.source = "oscillator";
  trajectory.state_names = {"x", "v"};
  trajectory.control_names = {"u"};
  const int samples = 2001;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(samples, 0.0, 20.0);
  integrators::Rk4Options rk4;
  rk4.max_step = 0.01 / 10.0;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> level(-1.0, 1.0);
  for (int episode = 0; episode < 2; ++episode) {
    Eigen::MatrixXd u(samples, 1);
    double held = level(rng);
    for (int k = 0; k < samples; ++k) {
      if (k % 25 == 0) held = level(rng);
      u(k, 0) = held;
    }
    const Eigen::Vector2d x0(episode == 0 ? 1.0 : -0.5, 0.0);
    const integrators::SimulationResult run =
        integrators::Rk4Integrator(rk4).Integrate(oscillator, x0, times, u);
    sysid::Episode e;
    e.t = run.times;
    e.x = run.states;
    e.u = u;
    e.id = episode;
    trajectory.episodes.push_back(std::move(e));
  }
  return trajectory;
}

inline std::vector<TrueTerm> OscillatorTruth() {
  return {{"v", 0, 1.0}, {"x", 1, -4.0}, {"v", 1, -0.5}, {"u", 1, 2.0}};
}

// Gaussian noise of σ = level·std(x_i) on every state (the controls stay exact).
inline sysid::Trajectory WithNoise(sysid::Trajectory trajectory, double level, std::uint64_t seed) {
  const Eigen::MatrixXd all = trajectory.StackedStates();
  const Eigen::RowVectorXd mean = all.colwise().mean();
  const Eigen::RowVectorXd std =
      ((all.rowwise() - mean).colwise().squaredNorm() / static_cast<double>(all.rows())).cwiseSqrt();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (sysid::Episode& e : trajectory.episodes) {
    for (Eigen::Index i = 0; i < e.x.rows(); ++i) {
      for (Eigen::Index j = 0; j < e.x.cols(); ++j) e.x(i, j) += level * std[j] * normal(rng);
    }
  }
  return trajectory;
}

// How a model's coefficients compare with the truth.
struct Score {
  int found = 0, spurious = 0, missed = 0;
  double worst_relative = 0.0;     // max over the true terms of |ξ − ξ*|/|ξ*| (1 for a missed one)
  double frobenius_relative = 0.0;  // ‖Ξ − Ξ*‖_F / ‖Ξ*‖_F
  bool support_right() const { return spurious == 0 && missed == 0; }
};

inline Score ScoreModel(const sysid::SparseModel& model, const std::vector<TrueTerm>& truth) {
  Eigen::MatrixXd expected = Eigen::MatrixXd::Zero(model.library().size(), model.state_dim());
  for (const TrueTerm& t : truth) expected(model.library().IndexOf(t.term), t.state) = t.value;
  Score score;
  const Eigen::MatrixXd& got = model.coefficients();
  for (Eigen::Index j = 0; j < got.rows(); ++j) {
    for (Eigen::Index k = 0; k < got.cols(); ++k) {
      const bool is_true = expected(j, k) != 0.0, is_kept = got(j, k) != 0.0;
      score.found += is_true && is_kept;
      score.spurious += !is_true && is_kept;
      score.missed += is_true && !is_kept;
      if (is_true) {
        score.worst_relative = std::max(score.worst_relative,
                                        std::abs(got(j, k) - expected(j, k)) / std::abs(expected(j, k)));
      }
    }
  }
  score.frobenius_relative = (got - expected).norm() / expected.norm();
  return score;
}

}  // namespace noisy_systems
