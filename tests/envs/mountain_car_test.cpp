// MountainCarContinuous-v0 against values computed by hand from the equations of
// docs/ENVS.md.
//
// The expected numbers were evaluated with Python 3 floats (IEEE double, the same C library's
// cos) writing Gymnasium's expressions in Gymnasium's order, the action rounded to float32 first
// and the stored state rounded to float32 (struct.pack('f')); printed with 17 significant digits.
// Comparisons are exact for the same reasons as in the other env tests.

#include "envs/mountain_car.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <map>

#include "test_util.hpp"

namespace {

using envs::MountainCar;
using envs::MountainCarParams;

Eigen::VectorXd V(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double value : values) v[i++] = value;
  return v;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(mountain_car)

BOOST_AUTO_TEST_CASE(spec_matches_gymnasium) {
  const envs::MountainCarTask task;
  BOOST_TEST(task.spec().id == "MountainCarContinuous-v0");
  BOOST_TEST(task.spec().max_episode_steps == 999);
  BOOST_TEST(*task.spec().reward_threshold == 90.0);
  BOOST_TEST(task.spec().observation_low[0] == static_cast<double>(-1.2f));
  BOOST_TEST(task.spec().observation_high[1] == static_cast<double>(0.07f));
}

// One step: the doubles are (-0.48927684296840646, 0.01072315703159353); the stored state is
// their float32 rounding.
BOOST_AUTO_TEST_CASE(one_step_stores_the_state_in_float32) {
  MountainCar env;
  env.ResetToState(V({-0.5, 0.01}));
  const envs::StepResult result = env.Step(V({0.6}));
  BOOST_TEST(env.state()[0] == -0.48927685618400574);
  BOOST_TEST(env.state()[1] == 0.010723156854510307);
  BOOST_TEST(env.state()[0] != -0.48927684296840646);  // not the double value
  BOOST_TEST(result.reward == -0.036000002861023006);  // -0.1 * float32(0.6)^2
  BOOST_TEST(!result.terminated);
  // The observation is the stored state.
  BOOST_TEST((env.observation() - env.state()).norm() == 0.0);
}

// The car hits the left wall: the position is clipped to -1.2 and the negative velocity is set to
// 0; the stored position is float32(-1.2) = -1.2000000476837158.
BOOST_AUTO_TEST_CASE(left_wall_stops_the_car) {
  MountainCar env;
  env.ResetToState(V({-1.19, -0.05}));
  const envs::StepResult result = env.Step(V({-1.0}));
  BOOST_TEST(env.state()[0] == -1.2000000476837158);
  BOOST_TEST(env.state()[1] == 0.0);
  BOOST_TEST(result.reward == -0.1);
}

// a = 2.5 pushes with force 1 but the reward is -0.1 * 2.5^2 = -0.625.
BOOST_AUTO_TEST_CASE(reward_uses_the_unclipped_action) {
  MountainCar env;
  env.ResetToState(V({-0.5, 0.0}));
  const envs::StepResult result = env.Step(V({2.5}));
  BOOST_TEST(env.state()[0] == -0.4986768364906311);
  BOOST_TEST(env.state()[1] == 0.0013231569901108742);
  BOOST_TEST(result.reward == -0.625);
  BOOST_TEST(env.task().Control(V({2.5}))[0] == 1.0);
}

// From (0.4306878447532654, 0.019999999552965164) with a = 0 the double position is
// 0.4500000003802893 >= 0.45: the goal is reached (reward 100). Its float32 store is
// 0.44999998807907104 < 0.45, so a goal test on the stored state would have missed it.
BOOST_AUTO_TEST_CASE(goal_is_tested_on_the_double_values) {
  MountainCar env;
  env.ResetToState(V({0.4306878447532654, 0.019999999552965164}));
  const envs::StepResult result = env.Step(V({0.0}));
  BOOST_TEST(result.terminated);
  BOOST_TEST(result.reward == 100.0);
  BOOST_TEST(env.state()[0] == 0.44999998807907104);
  BOOST_TEST(env.state()[1] == 0.01931215636432171);
  BOOST_TEST(!env.task().Terminated(env.state()));
}

BOOST_AUTO_TEST_CASE(goal_reward_pays_100_minus_the_action_cost) {
  const envs::MountainCarTask task;
  BOOST_TEST(task.Reward(V({0.4, 0.05}), V({0.5}), V({0.46, 0.0})) == 100.0 - 0.025);
  BOOST_TEST(task.Reward(V({0.4, 0.05}), V({0.5}), V({0.46, -0.001})) == -0.025);
}

BOOST_AUTO_TEST_CASE(reset_keeps_the_position_in_double_with_zero_velocity) {
  MountainCar env;
  env.Reset(11);
  BOOST_TEST(env.state()[1] == 0.0);
  BOOST_TEST(env.state()[0] >= -0.6);
  BOOST_TEST(env.state()[0] < -0.4);
  // A draw of 53 random bits is almost never a float32 value.
  BOOST_TEST(env.state()[0] != envs::RoundToFloat32(env.state()[0]));
}

BOOST_AUTO_TEST_CASE(state_limits_apply_the_clips_and_the_wall) {
  const envs::MountainCarTask task;
  Eigen::VectorXd state = V({-1.3, -0.01});
  task.ApplyStateLimits(state);
  BOOST_TEST(state[0] == -1.2);
  BOOST_TEST(state[1] == 0.0);
  state = V({0.7, 0.09});
  task.ApplyStateLimits(state);
  BOOST_TEST(state[0] == 0.6);
  BOOST_TEST(state[1] == 0.07);
}

BOOST_AUTO_TEST_CASE(true_model_has_the_coefficients_of_envs_md) {
  const envs::MountainCarTask task;
  std::map<std::pair<std::string, std::string>, double> table;
  for (const auto& term : task.TrueModel()) table[{term.state, term.term}] = term.coefficient;
  auto c = [&](const char* state, const char* term) { return table.at({state, term}); };
  BOOST_TEST(table.size() == 7u);
  BOOST_TEST(c("velocity", "velocity") == 1.0);
  BOOST_TEST(c("velocity", "force") == 0.0015);
  BOOST_TEST(c("velocity", "cos(3*position)") == -0.0025);
  BOOST_TEST(c("position", "position") == 1.0);
  BOOST_TEST(c("position", "velocity") == 1.0);
  BOOST_TEST(c("position", "force") == 0.0015);
  BOOST_TEST(c("position", "cos(3*position)") == -0.0025);
  // With viscous damping the velocity coefficient drops by power * b.
  for (const auto& term : task.TrueModel({.viscous = 2.0})) {
    if (term.term == "velocity") BOOST_TEST(term.coefficient == 1.0 - 0.0015 * 2.0);
  }
}

// One test per effect: an extra force dF changes velocity' by power * dF (before the float32
// store). From (-0.3, 0.03) with a = 0.5 the step stays away from the speed clip.
void CheckForceChange(const envs::Effects& effects, double action, double force_change) {
  const Eigen::VectorXd start = V({-0.3, 0.03});
  MountainCar standard;
  MountainCar changed(effects);
  Eigen::VectorXd a(2), b(2);
  standard.TrueStep(start, V({action}), a);
  changed.TrueStep(start, V({action}), b);
  const double expected = MountainCarParams::kPower * force_change;
  // Both stored velocities (~0.03, float32 spacing 2^-29 ~ 1.9e-9) are rounded by up to half a
  // float32 spacing: the difference is off by at most ~1.9e-9; 4e-9 allows that with margin,
  // while every expected change is >= 2.7e-5.
  BOOST_TEST(std::abs((b[1] - a[1]) - expected) < 4e-9);
}

BOOST_AUTO_TEST_CASE(viscous_adds_minus_b_times_velocity) {
  CheckForceChange({.viscous = 2.0}, 0.5, -2.0 * 0.03);
}
BOOST_AUTO_TEST_CASE(coulomb_adds_minus_mu_times_sign_of_velocity) {
  CheckForceChange({.coulomb = 0.1}, 0.5, -0.1);
}
BOOST_AUTO_TEST_CASE(drag_adds_minus_c_times_velocity_squared) {
  CheckForceChange({.drag = 20.0}, 0.5, -20.0 * 0.03 * 0.03);
}
BOOST_AUTO_TEST_CASE(deadzone_removes_the_dead_band) {
  CheckForceChange({.deadzone = 0.2}, 0.5, -0.2);
}
BOOST_AUTO_TEST_CASE(saturation_lowers_the_force_limit) {
  CheckForceChange({.saturation = 0.7}, 0.5, -0.2);  // limit 0.3
}
BOOST_AUTO_TEST_CASE(bias_adds_a_constant_force) { CheckForceChange({.bias = -0.3}, 0.5, -0.3); }

BOOST_AUTO_TEST_SUITE_END()
