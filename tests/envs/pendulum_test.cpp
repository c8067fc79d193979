// Pendulum-v1 against values computed by hand from the equations of docs/ENVS.md.
//
// The expected numbers were evaluated with Python 3 floats (IEEE double, the same C library's sin
// and cos) writing Gymnasium's expressions in Gymnasium's order, the action rounded to float32
// first; printed with 17 significant digits. Comparisons are exact: the same IEEE operations in
// the same order with the same libm, and no fused multiply-add.

#include "envs/pendulum.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <map>

#include "test_util.hpp"

namespace {

using envs::Pendulum;
using envs::PendulumParams;

Eigen::VectorXd V(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double value : values) v[i++] = value;
  return v;
}

constexpr double kPi = 3.141592653589793;

}  // namespace

BOOST_AUTO_TEST_SUITE(pendulum)

BOOST_AUTO_TEST_CASE(spec_matches_gymnasium) {
  const envs::PendulumTask task;
  BOOST_TEST(task.spec().id == "Pendulum-v1");
  BOOST_TEST(task.spec().dt == 0.05);
  BOOST_TEST(task.spec().max_episode_steps == 200);
  BOOST_TEST(!task.spec().reward_threshold.has_value());
  BOOST_TEST(PendulumParams::kGravityGain == 15.0);
  BOOST_TEST(PendulumParams::kTorqueGain == 3.0);
}

// The float32 rounding of the action: 0.1 enters the dynamics as 0.10000000149011612.
BOOST_AUTO_TEST_CASE(one_step_matches_the_equations_with_the_float32_action) {
  Pendulum env;
  env.ResetToState(V({0.3, -1.5}));
  const envs::StepResult result = env.Step(V({0.1}));
  BOOST_TEST(env.state()[0] == 0.23683200776097607);
  BOOST_TEST(env.state()[1] == -1.263359844780478);
  BOOST_TEST(result.reward == -0.31501000000029794);
  BOOST_TEST(!result.terminated);
  BOOST_TEST(env.task().Control(V({0.1}))[0] == 0.10000000149011612);
}

// theta_dot' = 7.9 + (15 sin 0.5 + 3*2) * 0.05 = 8.56 is clipped to 8 before the angle update, so
// theta' = 0.5 + 8 * 0.05 = 0.9.
BOOST_AUTO_TEST_CASE(speed_is_clipped_before_the_angle_update) {
  Pendulum env;
  env.ResetToState(V({0.5, 7.9}));
  const envs::StepResult result = env.Step(V({2.0}));
  BOOST_TEST(env.state()[1] == 8.0);
  BOOST_TEST(env.state()[0] == 0.9);
  BOOST_TEST(result.reward == -6.495);  // -(0.25 + 0.1*62.41 + 0.001*4) on the pre-step state
}

// The angle grows past pi without wrapping; the reward uses the normalised angle
// angle_normalize(7) = 7 - 2 pi = 0.7168146928204138.
BOOST_AUTO_TEST_CASE(angle_is_unwrapped_and_the_reward_normalises_it) {
  Pendulum env;
  env.ResetToState(V({7.0, 3.0}));
  const envs::StepResult result = env.Step(V({-0.7}));
  BOOST_TEST(env.state()[0] == 7.169386997541362);
  BOOST_TEST(env.state()[1] == 3.387739950827231);
  BOOST_TEST(result.reward == -1.414313303826535);
  BOOST_TEST(envs::AngleNormalize(7.0) == 0.7168146928204138);
}

BOOST_AUTO_TEST_CASE(angle_normalize_follows_numpy_remainder) {
  // ((x + pi) mod 2pi) - pi with the divisor's sign: [-pi, pi), and pi maps to -pi.
  BOOST_TEST(envs::AngleNormalize(kPi) == -kPi);
  BOOST_TEST(envs::AngleNormalize(-kPi) == -kPi);
  BOOST_TEST(envs::AngleNormalize(0.0) == 0.0);
  // fmod is exact, and r + 2pi - pi rounds once each: within 2 ulp of 0.7168 (~2.2e-16).
  BOOST_TEST(std::abs(envs::AngleNormalize(-7.0) - (-7.0 + 2 * kPi)) < 4e-16);
}

// a = 5 is clipped to u = 2 in both the dynamics and the reward (0.001 * 4, not 0.001 * 25).
BOOST_AUTO_TEST_CASE(action_is_clipped_for_dynamics_and_reward) {
  Pendulum env;
  env.ResetToState(V({-2.0, 0.5}));
  const envs::StepResult result = env.Step(V({5.0}));
  BOOST_TEST(env.state()[0] == -1.994098653505963);
  BOOST_TEST(env.state()[1] == 0.11802692988073865);
  BOOST_TEST(result.reward == -4.029);
  BOOST_TEST(env.task().Reward(V({-2.0, 0.5}), V({5.0}), env.state()) == -4.029);
}

BOOST_AUTO_TEST_CASE(observation_is_cos_sin_and_speed_in_float32) {
  const envs::PendulumTask task;
  const Eigen::VectorXd obs = task.Observation(V({0.3, -1.5}));
  BOOST_TEST(obs[0] == 0.9553365111351013);
  BOOST_TEST(obs[1] == 0.29552021622657776);
  BOOST_TEST(obs[2] == -1.5);
}

BOOST_AUTO_TEST_CASE(never_terminates_and_truncates_at_200_steps) {
  Pendulum env;
  env.Reset(3);
  envs::StepResult result;
  for (int k = 0; k < 200; ++k) {
    result = env.Step(V({2.0}));
    BOOST_TEST_REQUIRE(!result.terminated);
    BOOST_TEST_REQUIRE(result.truncated == (k == 199));
  }
}

BOOST_AUTO_TEST_CASE(state_limits_clip_the_speed_only) {
  const envs::PendulumTask task;
  Eigen::VectorXd state = V({12.0, -9.5});
  task.ApplyStateLimits(state);
  BOOST_TEST(state[0] == 12.0);
  BOOST_TEST(state[1] == -8.0);
}

// The true discrete map of ENVS.md, and that it reproduces the step away from the clip.
BOOST_AUTO_TEST_CASE(true_model_has_the_coefficients_of_envs_md) {
  const envs::PendulumTask task;
  std::map<std::pair<std::string, std::string>, double> table;
  for (const auto& term : task.TrueModel()) table[{term.state, term.term}] = term.coefficient;
  auto c = [&](const char* state, const char* term) { return table.at({state, term}); };
  BOOST_TEST(table.size() == 7u);
  // Products of the rounded constants 0.05 and 15 or 3: within a few ulp of the decimals.
  const double tolerance = 1e-15;
  BOOST_TEST(std::abs(c("theta_dot", "theta_dot") - 1.0) < tolerance);
  BOOST_TEST(std::abs(c("theta_dot", "sin(theta)") - 0.75) < tolerance);
  BOOST_TEST(std::abs(c("theta_dot", "torque") - 0.15) < tolerance);
  BOOST_TEST(std::abs(c("theta", "theta") - 1.0) < tolerance);
  BOOST_TEST(std::abs(c("theta", "theta_dot") - 0.05) < tolerance);
  BOOST_TEST(std::abs(c("theta", "sin(theta)") - 0.0375) < tolerance);
  BOOST_TEST(std::abs(c("theta", "torque") - 0.0075) < tolerance);
}

BOOST_AUTO_TEST_CASE(true_model_with_effects_predicts_the_step) {
  const envs::Effects effects{.viscous = 0.3, .coulomb = 0.2, .drag = 0.1, .bias = -0.4};
  const envs::PendulumTask task;
  const double theta = 0.7, theta_dot = -1.2, torque = 0.5;
  auto value = [&](const std::string& term) {
    if (term == "theta") return theta;
    if (term == "theta_dot") return theta_dot;
    if (term == "sin(theta)") return std::sin(theta);
    if (term == "torque") return torque;
    if (term == "sign(theta_dot)") return theta_dot > 0 ? 1.0 : -1.0;
    if (term == "theta_dot*abs(theta_dot)") return theta_dot * std::abs(theta_dot);
    if (term == "1") return 1.0;
    BOOST_FAIL("unexpected term " << term);
    return 0.0;
  };
  Eigen::VectorXd predicted = Eigen::VectorXd::Zero(2);
  for (const auto& term : task.TrueModel(effects)) {
    predicted[term.state == "theta" ? 0 : 1] += term.coefficient * value(term.term);
  }
  Eigen::VectorXd next(2);
  Pendulum::Dynamics(effects, V({theta, theta_dot}), torque, next);
  // Sums of O(1) terms in another order: agreement to a few ulp of the O(1) state.
  BOOST_TEST((predicted - next).cwiseAbs().maxCoeff() < 1e-14);
  // A dead zone or saturation is not linear in any term: no true model.
  BOOST_TEST(task.TrueModel({.deadzone = 0.1}).empty());
}

// One test per effect: an extra joint torque d_tau changes theta_dot' by 3/(m l^2) d_tau dt and
// theta' by dt times that (semi-implicit Euler). From (0.3, 2.0) with u = 1.5 the step stays away
// from the speed clip (theta_dot' ~ 2.45).
void CheckTorqueChange(const envs::Effects& effects, double action, double torque_change) {
  const Eigen::VectorXd start = V({0.3, 2.0});
  Pendulum standard;
  Pendulum changed(effects);
  Eigen::VectorXd a(2), b(2);
  standard.TrueStep(start, V({action}), a);
  changed.TrueStep(start, V({action}), b);
  const double expected = PendulumParams::kTorqueGain * torque_change * PendulumParams::kDt;
  // theta_dot' ~ 2.5 is rounded once per step (~4e-16); 1e-13 catches any wrong factor.
  BOOST_TEST(std::abs((b[1] - a[1]) - expected) < 1e-13);
  BOOST_TEST(std::abs((b[0] - a[0]) - PendulumParams::kDt * expected) < 1e-13);
}

BOOST_AUTO_TEST_CASE(viscous_adds_minus_b_times_theta_dot) {
  CheckTorqueChange({.viscous = 0.4}, 1.5, -0.4 * 2.0);
}
BOOST_AUTO_TEST_CASE(coulomb_adds_minus_mu_times_sign_of_theta_dot) {
  CheckTorqueChange({.coulomb = 0.3}, 1.5, -0.3);
}
BOOST_AUTO_TEST_CASE(drag_adds_minus_c_times_theta_dot_squared) {
  CheckTorqueChange({.drag = 0.2}, 1.5, -0.2 * 4.0);
}
BOOST_AUTO_TEST_CASE(deadzone_removes_the_dead_band) {
  CheckTorqueChange({.deadzone = 0.5}, 1.5, -0.5);    // 1.5 -> 1.0
  CheckTorqueChange({.deadzone = 0.5}, -0.25, 0.25);  // inside the band -> 0
}
BOOST_AUTO_TEST_CASE(saturation_lowers_the_torque_limit) {
  CheckTorqueChange({.saturation = 0.8}, 1.5, -0.3);  // limit 1.2
  CheckTorqueChange({.saturation = 0.8}, 1.0, 0.0);   // below the limit: unchanged
}
BOOST_AUTO_TEST_CASE(bias_adds_a_constant_torque) { CheckTorqueChange({.bias = 0.25}, 1.5, 0.25); }

BOOST_AUTO_TEST_CASE(zero_effects_are_the_standard_env) {
  Pendulum standard;
  Pendulum zero(envs::Effects{.viscous = 0.0, .bias = 0.0});
  BOOST_TEST(!standard.effects().any());
  Eigen::VectorXd a(2), b(2);
  standard.TrueStep(V({0.3, -1.5}), V({0.1}), a);
  zero.TrueStep(V({0.3, -1.5}), V({0.1}), b);
  BOOST_TEST((a - b).norm() == 0.0);
}

BOOST_AUTO_TEST_SUITE_END()
