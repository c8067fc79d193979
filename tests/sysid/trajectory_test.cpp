// Tests for sysid/trajectory.hpp: splitting a table into episodes, and every error of that step.

#include "sysid/trajectory.hpp"

#include <boost/test/unit_test.hpp>
#include <stdexcept>
#include <string>

#include "test_util.hpp"

namespace {

using test_util::MessageContains;

sysid::Trajectory Make(std::string_view csv, const sysid::TrajectoryColumns& columns) {
  return sysid::MakeTrajectory(sysid::ParseCsv(csv, "data.csv"), columns);
}

sysid::TrajectoryColumns Columns(std::vector<std::string> state,
                                 std::vector<std::string> control = {}) {
  sysid::TrajectoryColumns columns;
  columns.state = std::move(state);
  columns.control = std::move(control);
  return columns;
}

// The layout `sindy record` writes: the last row of each episode has no action or reward.
constexpr std::string_view kRecorded =
    "episode,step,t,theta,omega,action,reward\n"
    "0,0,0,0.1,0,1,-0.5\n"
    "0,1,0.05,0.11,0.2,-1,-0.4\n"
    "# a comment between rows\n"
    "0,2,0.1,0.12,0.1,,\n"
    "1,0,0,-0.3,0,0.5,-1\n"
    "1,1,0.05,-0.31,-0.2,,\n";

}  // namespace

BOOST_AUTO_TEST_SUITE(trajectory)

BOOST_AUTO_TEST_CASE(splits_the_recorded_layout_into_episodes_and_holds_the_last_action) {
  const sysid::Trajectory trajectory = Make(kRecorded, Columns({"theta", "omega"}, {"action"}));
  BOOST_TEST(trajectory.source == "data.csv");
  BOOST_TEST(trajectory.state_dim() == 2);
  BOOST_TEST(trajectory.control_dim() == 1);
  BOOST_REQUIRE(trajectory.episodes.size() == 2u);
  BOOST_TEST(trajectory.num_samples() == 5);

  const sysid::Episode& first = trajectory.episodes[0];
  BOOST_TEST(first.id == 0.0);
  BOOST_REQUIRE(first.num_samples() == 3);
  BOOST_TEST(first.t(1) == 0.05);
  BOOST_TEST(first.x(2, 0) == 0.12);
  BOOST_TEST(first.x(1, 1) == 0.2);
  BOOST_TEST(first.u(0, 0) == 1.0);
  BOOST_TEST(first.u(1, 0) == -1.0);
  BOOST_TEST(first.u(2, 0) == -1.0);  // empty on the last row: the previous action is held
  BOOST_TEST((first.lines == std::vector<long>{2, 3, 5}));

  const sysid::Episode& second = trajectory.episodes[1];
  BOOST_TEST(second.id == 1.0);
  BOOST_REQUIRE(second.num_samples() == 2);
  BOOST_TEST(second.x(0, 0) == -0.3);
  BOOST_TEST(second.u(1, 0) == 0.5);
  BOOST_TEST((second.lines == std::vector<long>{6, 7}));

  const Eigen::MatrixXd states = trajectory.StackedStates();
  BOOST_TEST(states.rows() == 5);
  BOOST_TEST(states(3, 0) == -0.3);
  BOOST_TEST(states(4, 1) == -0.2);
  const Eigen::MatrixXd controls = trajectory.StackedControls();
  BOOST_TEST(controls.rows() == 5);
  BOOST_TEST(controls(2, 0) == -1.0);
  BOOST_TEST(controls(4, 0) == 0.5);
}

BOOST_AUTO_TEST_CASE(a_table_without_an_episode_column_is_one_episode) {
  const sysid::Trajectory trajectory = Make("t,x\n0,1\n0.1,2\n0.3,4\n", Columns({"x"}));
  BOOST_REQUIRE(trajectory.episodes.size() == 1u);
  BOOST_TEST(trajectory.episodes[0].id == 0.0);
  BOOST_TEST(trajectory.episodes[0].num_samples() == 3);
  BOOST_TEST(trajectory.episodes[0].u.cols() == 0);
  BOOST_TEST(trajectory.episodes[0].x(2, 0) == 4.0);
}

BOOST_AUTO_TEST_CASE(named_episode_and_time_columns_are_used) {
  sysid::TrajectoryColumns columns = Columns({"x"});
  columns.time = "time";
  columns.episode = "run";
  const sysid::Trajectory trajectory = Make("run,time,x\n7,0,1\n7,1,2\n3,0,5\n3,2,6\n", columns);
  BOOST_REQUIRE(trajectory.episodes.size() == 2u);
  BOOST_TEST(trajectory.episodes[0].id == 7.0);
  BOOST_TEST(trajectory.episodes[1].id == 3.0);
  BOOST_TEST(trajectory.episodes[1].t(1) == 2.0);
  // "episode" used as a state is not taken as the episode column.
  const sysid::Trajectory as_state = Make("t,episode\n0,1\n1,2\n", Columns({"episode"}));
  BOOST_TEST(as_state.episodes.size() == 1u);
}

BOOST_AUTO_TEST_CASE(rejects_missing_columns_naming_role_and_columns) {
  BOOST_CHECK_EXCEPTION(
      Make("t,x\n0,1\n", Columns({"x", "v"})), std::runtime_error,
      MessageContains("data.csv:1:1: no column 'v' (needed as a state); the columns are t, x"));
  BOOST_CHECK_EXCEPTION(Make("t,x\n0,1\n", Columns({"x"}, {"u"})), std::runtime_error,
                        MessageContains("data.csv:1:1: no column 'u' (needed as a control)"));
  sysid::TrajectoryColumns columns = Columns({"x"});
  columns.time = "time";
  BOOST_CHECK_EXCEPTION(Make("t,x\n0,1\n", columns), std::runtime_error,
                        MessageContains("data.csv:1:1: no column 'time' (needed as the time "
                                        "column)"));
  columns = Columns({"x"});
  columns.episode = "run";
  BOOST_CHECK_EXCEPTION(Make("t,x\n0,1\n", columns), std::runtime_error,
                        MessageContains("data.csv:1:1: no column 'run' (needed as the episode "
                                        "column)"));
}

BOOST_AUTO_TEST_CASE(rejects_empty_state_time_and_episode_cells) {
  BOOST_CHECK_EXCEPTION(Make("t,x,y\n0,1,2\n1,,3\n2,4,5\n", Columns({"x", "y"})),
                        std::runtime_error,
                        MessageContains("data.csv:3:3: empty cell in the state column 'x'"));
  // An empty state is an error on an episode's last row too.
  BOOST_CHECK_EXCEPTION(Make("t,x,y\n0,1,2\n1,2, \n", Columns({"x", "y"})), std::runtime_error,
                        MessageContains("data.csv:3:5: empty cell in the state column 'y'"));
  BOOST_CHECK_EXCEPTION(Make("t,x\n0,1\n,2\n", Columns({"x"})), std::runtime_error,
                        MessageContains("data.csv:3:1: empty cell in the time column 't'"));
  BOOST_CHECK_EXCEPTION(Make("episode,t,x\n0,0,1\n,1,2\n", Columns({"x"})), std::runtime_error,
                        MessageContains("data.csv:3:1: empty cell in the episode column "
                                        "'episode'"));
}

BOOST_AUTO_TEST_CASE(rejects_an_empty_control_except_on_an_episodes_last_row) {
  const std::string csv =
      "episode,t,x,u\n"
      "0,0,1,0.5\n"
      "0,1,2,\n"  // not the last row of episode 0
      "0,2,3,\n";
  BOOST_CHECK_EXCEPTION(Make(csv, Columns({"x"}, {"u"})), std::runtime_error,
                        MessageContains("data.csv:3:7: empty cell in the control column 'u'; "
                                        "expected a value on every row but an episode's last"));
  BOOST_CHECK_EXCEPTION(Make("episode,t,x,u\n0,0,1,\n1,0,2,1\n1,1,3,\n", Columns({"x"}, {"u"})),
                        std::runtime_error,
                        MessageContains("data.csv:2:7: empty cell in the control column 'u' on "
                                        "the only row of episode 0"));
}

BOOST_AUTO_TEST_CASE(rejects_time_that_does_not_increase_and_names_both_times) {
  BOOST_CHECK_EXCEPTION(Make("t,x\n0,1\n0.1,2\n0.1,3\n", Columns({"x"})), std::runtime_error,
                        MessageContains("data.csv:4:1: time 0.1 in column 't' is not after the "
                                        "previous row's 0.1 (line 3)"));
  BOOST_CHECK_EXCEPTION(Make("x, t\n1, 0\n2, 0.5\n3, 0.25\n", Columns({"x"})), std::runtime_error,
                        MessageContains("data.csv:4:4: time 0.25 in column 't' is not after the "
                                        "previous row's 0.5 (line 3)"));
  // Time may restart at a new episode.
  BOOST_CHECK_NO_THROW(Make("episode,t,x\n0,0,1\n0,1,2\n1,0,3\n1,1,4\n", Columns({"x"})));
}

BOOST_AUTO_TEST_CASE(rejects_an_episode_that_comes_back) {
  const std::string csv =
      "episode,t,x\n"
      "0,0,1\n"
      "0,1,2\n"
      "1,0,3\n"
      "0,2,4\n";
  BOOST_CHECK_EXCEPTION(Make(csv, Columns({"x"})), std::runtime_error,
                        MessageContains("data.csv:5:1: episode 0 appears again after episode 1 "
                                        "(it started on line 2)"));
}

BOOST_AUTO_TEST_CASE(validate_rejects_no_states_and_a_name_in_two_roles) {
  sysid::TrajectoryColumns columns;
  BOOST_CHECK_EXCEPTION(columns.Validate(), std::invalid_argument,
                        MessageContains("TrajectoryColumns::state is empty"));
  columns = Columns({"x", "u"}, {"u"});
  BOOST_CHECK_EXCEPTION(columns.Validate(), std::invalid_argument,
                        MessageContains("column 'u' is used twice (as a state and as a control)"));
  columns = Columns({"t"});
  BOOST_CHECK_EXCEPTION(columns.Validate(), std::invalid_argument,
                        MessageContains("column 't' is used twice (as the time and as a state)"));
  BOOST_CHECK_EXCEPTION(Make("t,x\n0,1\n", Columns({"x", "x"})), std::invalid_argument,
                        MessageContains("column 'x' is used twice"));
}

BOOST_AUTO_TEST_CASE(uniform_time_step_returns_the_step_or_names_the_irregular_line) {
  const std::string uniform = "episode,t,x\n0,0,1\n0,0.05,2\n0,0.1,3\n1,0,1\n1,0.05,2\n";
  BOOST_TEST(sysid::UniformTimeStep(Make(uniform, Columns({"x"}))) == 0.05);
  const std::string irregular = "episode,t,x\n0,0,1\n0,0.05,2\n0,0.1,3\n1,0,1\n1,0.06,2\n";
  BOOST_CHECK_EXCEPTION(sysid::UniformTimeStep(Make(irregular, Columns({"x"}))), std::runtime_error,
                        MessageContains("data.csv:6: time step 0.06 (from t = 0 to 0.06) differs "
                                        "from the first step 0.05 (line 3)"));
  // A relative tolerance that admits it.
  BOOST_TEST(sysid::UniformTimeStep(Make(irregular, Columns({"x"})), 0.5) == 0.05);
  BOOST_CHECK_EXCEPTION(sysid::UniformTimeStep(Make("episode,t,x\n0,0,1\n1,0,2\n", Columns({"x"}))),
                        std::runtime_error,
                        MessageContains("data.csv: no episode has two samples"));
}

BOOST_AUTO_TEST_SUITE_END()
