// Tests of envs/recording.hpp: the rows of a recording against the env's exact map
// (Task::TrueModel), its reward and observation, the row layout, repeatability under a seed, and
// the errors for bad options.
#include "envs/recording.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

Eigen::VectorXd V(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (const double value : values) v[i++] = value;
  return v;
}

// The index of column `name` of a recording.
int Col(const envs::Recording& recording, const std::string& name) {
  for (std::size_t i = 0; i < recording.columns.size(); ++i) {
    if (recording.columns[i] == name) return static_cast<int>(i);
  }
  BOOST_FAIL("no column " << name);
  return -1;
}

// A term of the Pendulum's true models (pendulum_test.cpp lists them) at (theta, theta_dot, torque).
double PendulumTerm(const std::string& term, double theta, double theta_dot, double torque) {
  if (term == "theta") return theta;
  if (term == "theta_dot") return theta_dot;
  if (term == "sin(theta)") return std::sin(theta);
  if (term == "torque") return torque;
  if (term == "1") return 1.0;
  if (term == "sign(theta_dot)") return theta_dot > 0 ? 1.0 : (theta_dot < 0 ? -1.0 : 0.0);
  if (term == "theta_dot*abs(theta_dot)") return theta_dot * std::abs(theta_dot);
  BOOST_FAIL("unexpected term " << term);
  return 0.0;
}

// Checks every transition of a Pendulum recording against the exact map of `effects`: row k's
// state, with its `torque` column, gives row k+1's state; and its reward and flags, observation
// and time are Gymnasium's. Returns the number of transitions checked against the map.
int CheckPendulumRows(const envs::Recording& recording, const envs::Effects& effects, int steps) {
  const envs::Task& task = envs::GetTask("pendulum");
  const std::vector<envs::TrueTerm> model = task.TrueModel(effects);
  BOOST_TEST_REQUIRE(!model.empty());
  const Eigen::MatrixXd& v = recording.values;
  const int theta = Col(recording, "theta"), theta_dot = Col(recording, "theta_dot");
  const int action = Col(recording, "action"), torque = Col(recording, "torque");
  const int reward = Col(recording, "reward"), truncated = Col(recording, "truncated");
  const int obs = Col(recording, "obs_0"), episode = Col(recording, "episode");
  int checked = 0;
  Eigen::Index row = 0;
  for (std::size_t e = 0; e < recording.episodes.size(); ++e) {
    const envs::EpisodeSummary& summary = recording.episodes[e];
    BOOST_TEST(summary.steps == steps);  // Pendulum never terminates
    BOOST_TEST(summary.truncated);
    double total = 0.0;
    for (int k = 0; k <= summary.steps; ++k, ++row) {
      BOOST_TEST(v(row, episode) == static_cast<double>(e));
      BOOST_TEST(v(row, Col(recording, "step")) == k);
      BOOST_TEST(v(row, Col(recording, "t")) == k * 0.05);
      const Eigen::VectorXd state = V({v(row, theta), v(row, theta_dot)});
      const Eigen::VectorXd observation = task.Observation(state);
      for (int i = 0; i < 3; ++i) BOOST_TEST(v(row, obs + i) == observation[i]);
      if (k == summary.steps) {  // the final state: nothing was done in it
        for (const int c : {action, reward, truncated, torque}) BOOST_TEST(std::isnan(v(row, c)));
        continue;
      }
      BOOST_TEST(v(row, torque) == task.Control(V({v(row, action)}))[0]);
      BOOST_TEST(v(row, truncated) == (k + 1 == steps ? 1.0 : 0.0));
      const Eigen::VectorXd next = V({v(row + 1, theta), v(row + 1, theta_dot)});
      // The reward is the task's (the nominal action; effects are hidden from it).
      BOOST_TEST(v(row, reward) == task.Reward(state, V({v(row, action)}), next));
      total += v(row, reward);
      if (task.spec().AtStateLimit(next)) continue;  // the speed clip: not the smooth map
      Eigen::VectorXd predicted = Eigen::VectorXd::Zero(2);
      for (const envs::TrueTerm& term : model) {
        predicted[term.state == "theta" ? 0 : 1] +=
            term.coefficient * PendulumTerm(term.term, state[0], state[1], v(row, torque));
      }
      // The same O(1) products summed in another order than the env's: a few ulp of the
      // largest term (|theta| grows as the pendulum swings over; scaled by it).
      for (int i = 0; i < 2; ++i) {
        BOOST_TEST(std::abs(predicted[i] - next[i]) <= 1e-13 * (1.0 + std::abs(next[i])),
                   "episode " << e << " step " << k << " state " << i);
      }
      ++checked;
    }
    // Summed in the same order as the rows.
    BOOST_TEST(summary.total_reward == total);
  }
  BOOST_TEST(row == v.rows());
  return checked;
}

// Equal entries, NaN equal to NaN.
bool SameValues(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  return (a.array() == b.array() || (a.array().isNaN() && b.array().isNaN())).all();
}

}  // namespace

BOOST_AUTO_TEST_SUITE(recording)

BOOST_AUTO_TEST_CASE(columns_are_the_record_layout) {
  const std::vector<std::string> pendulum = {
      "episode",    "step",      "t",     "theta", "theta_dot", "action", "reward",
      "terminated", "truncated", "obs_0", "obs_1", "obs_2",     "torque"};
  const std::vector<std::string> columns = envs::RecordColumns(envs::GetTask("pendulum").spec());
  BOOST_TEST(columns == pendulum, boost::test_tools::per_element());
  const std::vector<std::string> cartpole = envs::RecordColumns(envs::GetTask("cartpole").spec());
  BOOST_TEST(cartpole.size() == 16u);
  BOOST_TEST(cartpole.back() == "force");
  envs::RecordOptions options;
  options.steps = 3;
  const envs::Recording recording = envs::Record("pendulum", options);
  BOOST_TEST(recording.columns == pendulum, boost::test_tools::per_element());
  BOOST_TEST(recording.values.rows() == 4);  // 3 transitions + the final state
  BOOST_TEST(recording.values.cols() == 13);
}

// 3 episodes of 200 random steps: every transition away from the speed clip is the exact map of
// docs/ENVS.md, the rewards sum to each episode's return, the last row is the final state.
BOOST_AUTO_TEST_CASE(pendulum_rows_follow_the_true_model) {
  envs::RecordOptions options;
  options.steps = 200;
  options.episodes = 3;
  options.seed = 5;
  const envs::Recording recording = envs::Record("Pendulum-v1", options);
  BOOST_TEST_REQUIRE(recording.episodes.size() == 3u);
  BOOST_TEST_REQUIRE(recording.values.rows() == 3 * 201);
  // Most transitions stay off the clip |theta_dot| = 8 under random torques.
  BOOST_TEST(CheckPendulumRows(recording, {}, 200) > 500);
  // Later episodes continue the seeded generator: fresh starts.
  BOOST_TEST(recording.values(0, 3) != recording.values(201, 3));
}

// With a hidden viscous torque the rows follow TrueModel(effects), and the control column stays
// the nominal torque.
BOOST_AUTO_TEST_CASE(a_hidden_effect_changes_the_map_not_the_control_column) {
  envs::RecordOptions options;
  options.steps = 100;
  options.seed = 2;
  options.effects.viscous = 0.4;
  options.exploration.kind = "sine";
  options.exploration.period = 17;
  const envs::Recording damped = envs::Record("pendulum", options);
  BOOST_TEST(CheckPendulumRows(damped, options.effects, 100) > 90);
  options.effects = {};
  const envs::Recording plain = envs::Record("pendulum", options);
  const int torque = Col(plain, "torque");
  BOOST_TEST(SameValues(plain.values.col(torque), damped.values.col(torque)));
  BOOST_TEST(plain.values(1, 4) != damped.values(1, 4));  // theta_dot after the first step
}

BOOST_AUTO_TEST_CASE(seeded_runs_repeat_and_other_seeds_differ) {
  envs::RecordOptions options;
  options.steps = 20;
  options.episodes = 2;
  options.seed = 7;
  options.exploration.kind = "alternating";
  options.exploration.explore = 0.3;
  const envs::Recording a = envs::Record("cartpole", options);
  const envs::Recording b = envs::Record("cartpole", options);
  BOOST_TEST(SameValues(a.values, b.values));
  options.seed = 8;
  const envs::Recording c = envs::Record("cartpole", options);
  BOOST_TEST(!SameValues(a.values, c.values));
}

// The values of tests/apps/record_test.cpp (hand-computed with Python floats): an exact start,
// actions played as given, every episode from the first action.
BOOST_AUTO_TEST_CASE(init_state_and_actions_are_played_exactly) {
  envs::RecordOptions options;
  options.init_state = V({0.3, -1.5});
  options.actions = {V({0.1}), V({5.0})};
  options.episodes = 2;
  const envs::Recording recording = envs::Record("pendulum", options);
  BOOST_TEST_REQUIRE(recording.values.rows() == 6);  // steps = the two actions, per episode
  for (const Eigen::Index start : {0, 3}) {
    const auto& v = recording.values;
    BOOST_TEST(v(start, Col(recording, "theta")) == 0.3);
    BOOST_TEST(v(start + 1, Col(recording, "theta")) == 0.23683200776097607);
    BOOST_TEST(v(start + 1, Col(recording, "theta_dot")) == -1.263359844780478);
    BOOST_TEST(v(start, Col(recording, "reward")) == -0.31501000000029794);
    BOOST_TEST(v(start, Col(recording, "torque")) == 0.10000000149011612);  // float32(0.1)
    BOOST_TEST(v(start + 1, Col(recording, "action")) == 5.0);
    BOOST_TEST(v(start + 1, Col(recording, "torque")) == 2.0);  // clipped
  }
  // Fewer steps than actions play the first ones.
  options.steps = 1;
  BOOST_TEST(envs::Record("pendulum", options).values.rows() == 4);
}

// From x = 2.39 moving right, the first push right ends the episode (x > 2.4).
BOOST_AUTO_TEST_CASE(an_episode_stops_when_it_terminates) {
  envs::RecordOptions options;
  options.init_state = V({2.39, 0.6, -0.05, 0.1});
  options.exploration.kind = "alternating";
  options.exploration.explore = 0.0;
  const envs::Recording recording = envs::Record("cartpole", options);
  BOOST_TEST_REQUIRE(recording.values.rows() == 2);
  BOOST_TEST(recording.episodes[0].steps == 1);
  BOOST_TEST(recording.episodes[0].terminated);
  BOOST_TEST(!recording.episodes[0].truncated);
  BOOST_TEST(recording.episodes[0].total_reward == 1.0);
  BOOST_TEST(recording.values(0, Col(recording, "terminated")) == 1.0);
  BOOST_TEST(recording.values(1, Col(recording, "x")) == 2.402);
  // The default step count is the env's limit (Pendulum never terminates).
  BOOST_TEST(envs::Record("pendulum", envs::RecordOptions{}).values.rows() == 201);
}

BOOST_AUTO_TEST_CASE(bad_options_throw_naming_the_option) {
  using Check = std::function<void(envs::RecordOptions&)>;
  struct Case {
    std::string env;
    Check set;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"pendulum", [](auto& o) { o.steps = -1; }, "--steps -1: must be >= 1"},
      {"pendulum", [](auto& o) { o.episodes = 0; }, "--episodes 0: must be >= 1"},
      {"acrobot", [](auto&) {}, "unknown env 'acrobot'; the envs are CartPole-v1 (cartpole)"},
      {"cartpole", [](auto& o) { o.effects.deadzone = 0.5; },
       "CartPole-v1 does not support the effect 'deadzone'"},
      {"pendulum", [](auto& o) { o.effects.saturation = 3; }, "Effects::saturation = 3"},
      {"cartpole", [](auto& o) { o.init_state = V({0, 0.5}); },
       "--init-state '0,0.5': 2 values; CartPole-v1's state has 4 (x, x_dot, theta, theta_dot)"},
      {"pendulum", [](auto& o) { o.init_state = V({0, NAN}); },
       "--init-state '0,nan': Pendulum-v1: the state theta_dot = nan; must be finite"},
      {"cartpole", [](auto& o) { o.actions = {V({1}), V({2})}; },
       "--actions line 2: CartPole-v1: action 2 is not one of 0..1"},
      {"pendulum", [](auto& o) { o.actions = {V({1, 2})}; },
       "--actions line 1: Pendulum-v1: the action has 2 components; expected 1"},
      {"pendulum", [](auto& o) {
         o.actions = {V({1}), V({2})};
         o.steps = 5;
       },
       "--steps 5: the actions hold 2 actions; each episode plays them from the first"},
      {"cartpole", [](auto& o) { o.exploration.kind = "zero"; },
       "--policy zero needs a continuous action"},
      {"pendulum", [](auto& o) { o.exploration.kind = "greedy"; },
       "--policy ExplorationOptions::kind = 'greedy'"},
  };
  for (const Case& test : cases) {
    BOOST_TEST_CONTEXT(test.message) {
      envs::RecordOptions options;
      options.steps = 3;
      test.set(options);
      BOOST_CHECK_EXCEPTION(envs::Record(test.env, options), std::invalid_argument,
                            MessageContains(test.message));
    }
  }
}

// MuJoCo's divergence is a DivergedError (a std::runtime_error) naming the episode and step.
BOOST_AUTO_TEST_CASE(a_diverging_env_throws_diverged_error) {
  envs::RecordOptions options;
  options.init_state = V({0, 0, 0, 5e9});
  BOOST_CHECK_EXCEPTION(envs::Record("invertedpendulum", options), envs::DivergedError,
                        MessageContains("InvertedPendulum-v4 diverged in episode 0 at step 0"));
  BOOST_CHECK_THROW(envs::Record("invertedpendulum", options), std::runtime_error);
}

BOOST_AUTO_TEST_SUITE_END()
