// The effect catalogue and its ERR / held-out criterion ranking (validation/effects.hpp).
#include "validation/effects.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "envs/env.hpp"
#include "sysid/fit.hpp"
#include "sysid/stlsq.hpp"
#include "test_util.hpp"
#include "validation/friction_data.hpp"

using test_util::MessageContains;

using validation_test::FrictionMap;

BOOST_AUTO_TEST_SUITE(effects)

// The missing sign(x) term ranks first, is significant, and its coefficient is the truth (the
// residual is exactly in span{x, u, sign(x)}, so least squares recovers it to rounding).
BOOST_AUTO_TEST_CASE(ranks_the_missing_friction_term_first) {
  const sysid::Trajectory data = FrictionMap(0.05, 0.0, 1);
  const sysid::SparseModel model = validation_test::FitMap(data);
  const validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, data, {});
  const validation::EffectRanking ranking = validation::RankEffects(model, residuals);
  BOOST_TEST_REQUIRE(ranking.winner().has_value());
  const validation::EffectCandidate& first = ranking.candidates[*ranking.winner()];
  BOOST_TEST(first.family == validation::EffectFamily::kCoulomb);
  BOOST_TEST(first.term == "sign(x)");
  BOOST_TEST(first.coefficient == -0.05, boost::test_tools::tolerance(1e-9));
  BOOST_TEST(first.err > 0.999999);
  BOOST_TEST(first.error_after < 1e-9 * first.error_before);
  BOOST_TEST(ranking.held_out_rows + ranking.training_rows == residuals.num_rows());
  // After adding it, the residual is at rounding level.
  BOOST_TEST(validation::ResidualAfter(model, residuals, first).cwiseAbs().maxCoeff() < 1e-12);
}

// With the exact structure and white noise of 0.05 (seeded), no candidate is significant.
BOOST_AUTO_TEST_CASE(no_false_alarm_on_white_noise) {
  for (unsigned seed : {2u, 3u, 4u}) {
    const sysid::Trajectory data = FrictionMap(0.0, 0.05, seed);
    const sysid::SparseModel model = validation_test::FitMap(data);
    const validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, data, {});
    const validation::EffectRanking ranking = validation::RankEffects(model, residuals);
    BOOST_TEST(!ranking.winner().has_value(),
               "seed " << seed << ": " << ranking.candidates[0].label);
  }
}

// An input acting two samples late: the delay family with L = 2 ranks first.
BOOST_AUTO_TEST_CASE(finds_the_lag_of_a_delayed_input) {
  const sysid::Trajectory data = FrictionMap(0.0, 0.0, 5, /*delay=*/2);
  const sysid::SparseModel model = validation_test::FitMap(data);
  const validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, data, {});
  const validation::EffectRanking ranking = validation::RankEffects(model, residuals);
  BOOST_TEST_REQUIRE(ranking.winner().has_value());
  const validation::EffectCandidate& first = ranking.candidates[*ranking.winner()];
  BOOST_TEST(first.family == validation::EffectFamily::kDelay);
  BOOST_TEST(first.lag == 2);
  BOOST_TEST(first.term == "u[k-2]");
}

// For a continuous model a candidate passes through the targets' differentiator; a smooth term
// comes back nearly unchanged (fd4 of the trapezoid integral of sin t at h = 0.01: the trapezoid
// error h²/12 ≈ 1e-5 dominates).
BOOST_AUTO_TEST_CASE(continuous_candidates_pass_through_the_differentiator) {
  sysid::Trajectory data;
  data.source = "inline";
  data.state_names = {"x"};
  sysid::Episode episode;
  const int n = 500;
  episode.t = Eigen::VectorXd::LinSpaced(n, 0.0, 0.01 * (n - 1));
  episode.x = episode.t.array().sin().matrix();
  episode.u.resize(n, 0);
  data.episodes.push_back(episode);
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.01, {"x"}, {},
                                 sysid::Library::FromStrings({"1"}), Eigen::MatrixXd::Zero(1, 1));
  sysid::DerivativeOptions fd4;
  fd4.method = sysid::DerivativeOptions::Method::kFiniteDifference4;
  const validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, data, fd4);
  validation::EffectCandidate candidate;
  candidate.term = "x";
  candidate.state = "x";
  const Eigen::VectorXd column = validation::CandidateColumn(candidate, residuals);
  BOOST_TEST((column - episode.x.col(0)).cwiseAbs().maxCoeff() < 2e-5);
}

// MuJoCo's InvertedPendulum-v4 has damping 1 on both joints (slider N·s/m, hinge N·m·s/rad). A
// continuous model with the cart-pole equations' terms (no velocity terms in the accelerations)
// is fitted by least squares; the diagnosis must find viscous damping in both joint velocities.
BOOST_AUTO_TEST_CASE(finds_the_joint_damping_of_mujoco_inverted_pendulum) {
  const auto env = envs::MakeEnv("invertedpendulum");
  sysid::Trajectory data;
  data.source = "InvertedPendulum-v4";
  data.state_names = {"x", "theta", "x_dot", "theta_dot"};
  data.control_names = {"force"};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-0.1, 0.1);
  for (int e = 0; e < 60; ++e) {
    env->Reset(static_cast<std::uint64_t>(e));
    std::vector<Eigen::VectorXd> states;
    std::vector<double> forces;
    for (int k = 0; k < 200; ++k) {
      const double action = uniform(rng);  // broadband: ±10 N on the cart
      states.push_back(env->state());
      forces.push_back(100.0 * envs::RoundToFloat32(action));
      if (env->Step(Eigen::VectorXd::Constant(1, action)).terminated) break;
    }
    if (states.size() < 12) continue;
    sysid::Episode episode;
    episode.id = e;
    const long n = static_cast<long>(states.size());
    episode.t.resize(n);
    episode.x.resize(n, 4);
    episode.u.resize(n, 1);
    for (long k = 0; k < n; ++k) {
      episode.t[k] = 0.04 * static_cast<double>(k);
      episode.x.row(k) = states[k].transpose();
      episode.u(k, 0) = forces[k];
    }
    data.episodes.push_back(episode);
  }
  BOOST_TEST_REQUIRE(data.num_samples() > 600);
  // The cart-pole terms near upright, without damping.
  const sysid::Library library = sysid::Library::FromStrings(
      {"x_dot", "theta_dot", "force", "sin(theta)", "theta_dot^2*sin(theta)",
       "sin(theta)*cos(theta)", "cos(theta)*force"});
  sysid::FitOptions options;
  options.derivative.method = sysid::DerivativeOptions::Method::kFiniteDifference2;
  const sysid::RegressionData regression = sysid::BuildRegression(data, options);
  const std::vector<std::string> variables = {"x", "theta", "x_dot", "theta_dot", "force"};
  const sysid::NormalEquations normal = sysid::FormNormalEquations(
      sysid::EvaluateLibrary(library, variables, regression.inputs), regression.targets);
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(7, 4);
  xi(0, 0) = 1.0;  // x' = x_dot
  xi(1, 1) = 1.0;  // theta' = theta_dot
  const std::vector<char> accelerations = {0, 0, 1, 1, 1, 1, 1};
  for (int i : {2, 3}) xi.col(i) = sysid::SolveOnSupport(normal, i, accelerations, 0.0);
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.04, data.state_names,
                                 data.control_names, library, xi);
  // The env holds each force over its step (zero-order hold), which the central difference
  // smears over two steps (a spurious one-sample "delay"): the one-step prediction residual with
  // a zero-order hold has no such artefact.
  const validation::ModelResiduals residuals = validation::ComputeOneStepResiduals(model, data, {});
  const validation::EffectRanking ranking = validation::RankEffects(model, residuals);
  bool cart_damping = false, hinge_damping = false;
  for (const char* state : {"x_dot", "theta_dot"}) {
    const auto best = ranking.best_for(state);
    BOOST_TEST_REQUIRE(best.has_value());
    const validation::EffectCandidate& c = ranking.candidates[*best];
    BOOST_TEST_MESSAGE("inverted pendulum " << state << ": first " << c.label << " coefficient "
                                            << c.coefficient << " ERR " << c.err << " significant "
                                            << c.significant);
    BOOST_TEST(c.family == validation::EffectFamily::kViscous, state);
    BOOST_TEST(c.significant, state);
    cart_damping = cart_damping || (c.significant && c.term == "x_dot");
    hinge_damping = hinge_damping || (c.significant && c.term == "theta_dot");
  }
  BOOST_TEST(cart_damping);
  BOOST_TEST(hinge_damping);
}

BOOST_AUTO_TEST_CASE(rejects_bad_options_and_unknown_user_terms) {
  validation::EffectOptions options;
  options.block_length = 1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("EffectOptions::block_length = 1"));
  options = {};
  options.min_improvement = 1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("EffectOptions::min_improvement"));
  options = {};
  options.user_terms = {"sin(q)"};
  const sysid::Trajectory data = FrictionMap(0.05, 0.0, 1);
  const sysid::SparseModel model = validation_test::FitMap(data);
  const validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, data, {});
  BOOST_CHECK_EXCEPTION(validation::RankEffects(model, residuals, options), std::invalid_argument,
                        MessageContains("uses 'q'"));
}

BOOST_AUTO_TEST_SUITE_END()
