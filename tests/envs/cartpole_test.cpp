// CartPole-v1 against values computed by hand from the equations of docs/ENVS.md.
//
// The expected numbers were evaluated with Python 3 floats (IEEE double, the same C library's sin
// and cos), writing Gymnasium's expressions in Gymnasium's order; they are printed with 17
// significant digits, so they read back to the same doubles. Comparisons are exact: our step
// performs the same IEEE operations in the same order with the same libm, and the build disables
// fused multiply-add.

#include "envs/cartpole.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "test_util.hpp"

namespace {

using envs::CartPole;
using test_util::MessageContains;

Eigen::VectorXd V(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double value : values) v[i++] = value;
  return v;
}

const Eigen::VectorXd kPush = V({1.0});
const Eigen::VectorXd kPull = V({0.0});

}  // namespace

BOOST_AUTO_TEST_SUITE(cartpole)

BOOST_AUTO_TEST_CASE(spec_matches_gymnasium) {
  CartPole env;
  const envs::EnvSpec& spec = env.spec();
  BOOST_TEST(spec.id == "CartPole-v1");
  BOOST_TEST(spec.dt == 0.02);
  BOOST_TEST(spec.max_episode_steps == 500);
  BOOST_TEST(*spec.reward_threshold == 475.0);
  BOOST_TEST(spec.action_space.type == envs::ActionType::kDiscrete);
  BOOST_TEST(spec.action_space.num_choices == 2);
  BOOST_TEST(envs::CartPoleParams::kThetaThreshold == 0.20943951023931953);
  // The observation box: float32(4.8) and float32(2 * 12 deg) = 0.41887903 (float32).
  BOOST_TEST(spec.observation_high[0] == static_cast<double>(4.8f));
  BOOST_TEST(spec.observation_high[2] == static_cast<double>(0.41887903f));
  BOOST_TEST(std::isinf(spec.observation_high[1]));
}

BOOST_AUTO_TEST_CASE(one_step_matches_the_equations_for_both_actions) {
  CartPole env;
  const Eigen::VectorXd start = V({0.01, -0.2, 0.03, 0.4});
  env.ResetToState(start);
  const envs::StepResult result = env.Step(kPush);
  BOOST_TEST(env.state()[0] == 0.006);  // x + tau * x_dot with the old velocity
  BOOST_TEST(env.state()[1] == -0.005316169155413664);
  BOOST_TEST(env.state()[2] == 0.038);
  BOOST_TEST(env.state()[3] == 0.11692433252290102);
  BOOST_TEST(result.reward == 1.0);
  BOOST_TEST(!result.terminated);
  BOOST_TEST(!result.truncated);

  env.ResetToState(start);
  env.Step(kPull);
  BOOST_TEST(env.state()[1] == -0.3955343820057583);
  BOOST_TEST(env.state()[3] == 0.7019882742589485);
}

// The step that crosses x = 2.4 terminates and still pays +1; a further step is an error.
BOOST_AUTO_TEST_CASE(terminating_step_on_the_track_limit_pays_one) {
  CartPole env;
  env.ResetToState(V({2.39, 0.6, -0.05, 0.1}));
  const envs::StepResult result = env.Step(kPush);
  BOOST_TEST(env.state()[0] == 2.402);
  BOOST_TEST(env.state()[1] == 0.7958015547443352);
  BOOST_TEST(env.state()[2] == -0.048);
  BOOST_TEST(env.state()[3] == -0.20802915644554562);
  BOOST_TEST(result.terminated);
  BOOST_TEST(result.reward == 1.0);
  BOOST_TEST(env.terminated());
  BOOST_CHECK_EXCEPTION(env.Step(kPush), std::logic_error, MessageContains("terminated"));
}

BOOST_AUTO_TEST_CASE(terminating_step_on_the_angle_limit) {
  CartPole env;
  env.ResetToState(V({0.0, 0.0, 0.205, 0.3}));
  const envs::StepResult result = env.Step(kPush);
  BOOST_TEST(env.state()[2] == 0.211);  // > 0.2094: the pole has fallen
  BOOST_TEST(env.state()[1] == 0.19170023810605125);
  BOOST_TEST(env.state()[3] == 0.07831940923290359);
  BOOST_TEST(result.terminated);
  BOOST_TEST(result.reward == 1.0);
}

BOOST_AUTO_TEST_CASE(termination_is_strict_at_the_thresholds) {
  const envs::CartPoleTask task;
  BOOST_TEST(!task.Terminated(V({2.4, 0, 0, 0})));
  BOOST_TEST(task.Terminated(V({std::nextafter(2.4, 3.0), 0, 0, 0})));
  BOOST_TEST(!task.Terminated(V({0, 0, -envs::CartPoleParams::kThetaThreshold, 0})));
  BOOST_TEST(task.Terminated(V({0, 0, -0.21, 0})));
}

BOOST_AUTO_TEST_CASE(observation_is_the_state_in_float32) {
  CartPole env;
  env.ResetToState(V({0.1, -0.2, 0.03, 0.4}));
  const Eigen::VectorXd obs = env.observation();
  BOOST_TEST(obs[0] == static_cast<double>(0.1f));
  BOOST_TEST(obs[1] == static_cast<double>(-0.2f));
  BOOST_TEST(obs[2] == static_cast<double>(0.03f));
  BOOST_TEST(obs[3] == static_cast<double>(0.4f));
  // The Step overload writes the observation of the new state.
  Eigen::VectorXd written(4);
  env.Step(kPush, written);
  BOOST_TEST((written - env.observation()).norm() == 0.0);
}

BOOST_AUTO_TEST_CASE(truncates_at_the_step_limit) {
  CartPole env;
  env.set_max_episode_steps(3);
  env.ResetToState(V({0, 0, 0, 0}));
  BOOST_TEST(!env.Step(kPush).truncated);
  BOOST_TEST(!env.Step(kPull).truncated);
  BOOST_TEST(env.Step(kPush).truncated);
  BOOST_TEST(env.elapsed_steps() == 3);
}

BOOST_AUTO_TEST_CASE(control_is_the_force_of_the_push) {
  const envs::CartPoleTask task;
  BOOST_TEST(task.Control(kPush)[0] == 10.0);
  BOOST_TEST(task.Control(kPull)[0] == -10.0);
  BOOST_TEST(task.Reward(V({0, 0, 0, 0}), kPush, V({3, 0, 0, 0})) == 1.0);
}

BOOST_AUTO_TEST_CASE(rejects_actions_other_than_zero_and_one) {
  CartPole env;
  env.ResetToState(V({0, 0, 0, 0}));
  BOOST_CHECK_EXCEPTION(env.Step(V({0.5})), std::invalid_argument,
                        MessageContains("is not one of 0..1"));
  BOOST_CHECK_EXCEPTION(env.Step(V({2.0})), std::invalid_argument, MessageContains("Discrete(2)"));
  BOOST_CHECK_EXCEPTION(env.Step(V({0.0, 1.0})), std::invalid_argument,
                        MessageContains("expected 1"));
}

BOOST_AUTO_TEST_CASE(true_step_equals_the_episode_step) {
  CartPole env;
  const Eigen::VectorXd start = V({0.01, -0.2, 0.03, 0.4});
  Eigen::VectorXd next(4);
  env.TrueStep(start, kPush, next);
  env.ResetToState(start);
  env.Step(kPush);
  BOOST_TEST((next - env.state()).norm() == 0.0);
}

// One test per effect. An extra force dF on the cart changes the accelerations by (linear in F)
//   d x_acc = dF (1/M + m_p l cos^2 / (M^2 D)),  d theta_acc = -dF cos / (M D),
//   D = l (4/3 - m_p cos^2 / M),
// so after one Euler step the velocities move by tau times these, and the positions not at all.
// x_dot = 0.8 so the velocity-dependent effects act; theta = 0.1 so cos differs from 1.
const Eigen::VectorXd kEffectStart = V({0.1, 0.8, 0.1, -0.3});

// Steps from kEffectStart with and without `effects` and checks the velocity changes against the
// formula above for the extra cart force `force_change` [N].
void CheckForceChange(const envs::Effects& effects, double action, double force_change) {
  using P = envs::CartPoleParams;
  const double c = std::cos(0.1);
  const double d = P::kLength * (4.0 / 3.0 - P::kMassPole * c * c / P::kTotalMass);
  CartPole standard;
  CartPole changed(effects);
  Eigen::VectorXd a(4), b(4);
  standard.TrueStep(kEffectStart, V({action}), a);
  changed.TrueStep(kEffectStart, V({action}), b);
  const double expected_x_dot =
      P::kTau * force_change *
      (1.0 / P::kTotalMass + P::kPoleMassLength * c * c / (P::kTotalMass * P::kTotalMass * d));
  const double expected_theta_dot = -P::kTau * force_change * c / (P::kTotalMass * d);
  // The velocities are O(1) and rounded once per step (~2e-16 each); the differences are
  // O(0.01-0.1), so 1e-13 absolute leaves a wide margin while catching any wrong factor.
  BOOST_TEST(std::abs((b[1] - a[1]) - expected_x_dot) < 1e-13);
  BOOST_TEST(std::abs((b[3] - a[3]) - expected_theta_dot) < 1e-13);
  BOOST_TEST(b[0] == a[0]);
  BOOST_TEST(b[2] == a[2]);
}

BOOST_AUTO_TEST_CASE(viscous_adds_minus_b_times_x_dot) {
  CheckForceChange({.viscous = 0.5}, 1.0, -0.5 * 0.8);
}
BOOST_AUTO_TEST_CASE(coulomb_adds_minus_mu_times_sign_of_x_dot) {
  CheckForceChange({.coulomb = 0.7}, 1.0, -0.7);
}
BOOST_AUTO_TEST_CASE(drag_adds_minus_c_times_x_dot_squared) {
  CheckForceChange({.drag = 2.0}, 0.0, -2.0 * 0.8 * 0.8);
}
BOOST_AUTO_TEST_CASE(saturation_limits_the_push) {
  CheckForceChange({.saturation = 4.0}, 1.0, -4.0);  // +10 N limited to +6 N
  CheckForceChange({.saturation = 4.0}, 0.0, 4.0);   // -10 N limited to -6 N
}
BOOST_AUTO_TEST_CASE(bias_adds_a_constant_force) { CheckForceChange({.bias = -1.5}, 0.0, -1.5); }

BOOST_AUTO_TEST_CASE(effects_are_off_by_default_and_zero_effects_are_the_standard_env) {
  CartPole standard;
  BOOST_TEST(!standard.effects().any());
  CartPole zero(envs::Effects{});
  const Eigen::VectorXd start = V({0.01, -0.2, 0.03, 0.4});
  Eigen::VectorXd a(4), b(4);
  standard.TrueStep(start, kPush, a);
  zero.TrueStep(start, kPush, b);
  BOOST_TEST((a - b).norm() == 0.0);
}

BOOST_AUTO_TEST_CASE(rejects_a_dead_zone_and_names_the_valid_effects) {
  BOOST_CHECK_EXCEPTION(CartPole(envs::Effects{.deadzone = 1.0}), std::invalid_argument,
                        MessageContains("does not support the effect 'deadzone'; its effects are "
                                        "viscous, coulomb, drag, saturation, bias"));
  BOOST_CHECK_EXCEPTION(CartPole(envs::Effects{.saturation = 10.0}), std::invalid_argument,
                        MessageContains("Effects::saturation = 10; must be < 10 N"));
}

BOOST_AUTO_TEST_SUITE_END()
