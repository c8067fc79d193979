// `sindy record` and `sindy envs`, run as a user runs them (build/sindy): exit codes, columns,
// the round trip of floats, and the error messages.

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "envs/recording.hpp"
#include "sysid/csv.hpp"
#include "test_util.hpp"

namespace {

using test_util::Contains;

using test_util::RunSindy;
using test_util::TempDir;

// The column of `table` named `name`.
Eigen::VectorXd Column(const sysid::Table& table, const std::string& name) {
  const int index = table.ColumnIndex(name);
  BOOST_TEST_REQUIRE(index >= 0, "no column " << name);
  return table.values.col(index);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(record)

BOOST_AUTO_TEST_CASE(writes_the_columns_of_the_contract) {
  TempDir dir;
  const auto result =
      RunSindy("record --env pendulum --steps 5 --seed 3 -o '" + (dir / "data.csv").string() + "'",
               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  BOOST_TEST(Contains(result.out, "Pendulum-v1"));
  const sysid::Table table = sysid::ReadCsv(dir / "data.csv");
  const std::vector<std::string> expected = {
      "episode",    "step",      "t",     "theta", "theta_dot", "action", "reward",
      "terminated", "truncated", "obs_0", "obs_1", "obs_2",     "torque"};
  BOOST_TEST(table.names == expected, boost::test_tools::per_element());
  BOOST_TEST_REQUIRE(table.num_rows() == 6);  // 5 transitions + the final state
  for (int k = 0; k <= 5; ++k) {
    BOOST_TEST(table.values(k, 0) == 0.0);
    BOOST_TEST(table.values(k, 1) == k);
    BOOST_TEST(table.values(k, 2) == k * 0.05);  // t = k*dt, written exactly
  }
  // The last row holds the final state with action, reward, flags and control empty.
  for (const char* name : {"action", "reward", "terminated", "truncated", "torque"}) {
    BOOST_TEST(std::isnan(Column(table, name)[5]), name);
  }
  BOOST_TEST(!std::isnan(Column(table, "theta")[5]));
  BOOST_TEST(table.empty_cells.size() == 5u);
  // Flags are 0/1; the fifth transition reaches the step count.
  const Eigen::VectorXd truncated = Column(table, "truncated");
  BOOST_TEST(truncated.head(4).sum() == 0.0);
  BOOST_TEST(truncated[4] == 1.0);
  BOOST_TEST(Column(table, "terminated").head(5).sum() == 0.0);
  // Random actions are float32 values inside the box; the torque is the clipped action.
  const Eigen::VectorXd action = Column(table, "action");
  const Eigen::VectorXd torque = Column(table, "torque");
  for (int k = 0; k < 5; ++k) {
    BOOST_TEST(std::abs(action[k]) <= 2.0);
    BOOST_TEST(action[k] == static_cast<double>(static_cast<float>(action[k])));
    BOOST_TEST(torque[k] == action[k]);
  }
}

// Hand-computed values (Python floats, the equations of ENVS.md, see tests/envs/pendulum_test.cpp)
// come back exactly from the CSV: every double is written so that it reads back to itself.
BOOST_AUTO_TEST_CASE(floats_round_trip_exactly) {
  TempDir dir;
  test_util::WriteText(dir / "actions.txt", "# one action per line\n0.1\r\n\n5.0\n");
  const auto result =
      RunSindy("record --env pendulum --init-state 0.3,-1.5 --actions '" +
                   (dir / "actions.txt").string() + "' -o '" + (dir / "data.csv").string() + "'",
               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const sysid::Table table = sysid::ReadCsv(dir / "data.csv");
  BOOST_TEST_REQUIRE(table.num_rows() == 3);  // the file's two actions
  BOOST_TEST(Column(table, "theta")[0] == 0.3);
  BOOST_TEST(Column(table, "theta")[1] == 0.23683200776097607);
  BOOST_TEST(Column(table, "theta_dot")[1] == -1.263359844780478);
  BOOST_TEST(Column(table, "reward")[0] == -0.31501000000029794);
  BOOST_TEST(Column(table, "action")[0] == 0.1);                  // the action as given
  BOOST_TEST(Column(table, "torque")[0] == 0.10000000149011612);  // float32(0.1)
  BOOST_TEST(Column(table, "action")[1] == 5.0);
  BOOST_TEST(Column(table, "torque")[1] == 2.0);                // clipped
  BOOST_TEST(Column(table, "obs_0")[0] == 0.9553365111351013);  // float32(cos 0.3)
  // Row k+1's state follows from row k's state and action: consecutive rows pair up.
  BOOST_TEST(Column(table, "step")[2] == 2.0);
}

BOOST_AUTO_TEST_CASE(same_seed_gives_the_same_file) {
  TempDir dir;
  for (const char* name : {"a.csv", "b.csv"}) {
    const auto result = RunSindy(
        "record --env cartpole --episodes 2 --steps 20 --seed 7 -o '" + (dir / name).string() + "'",
        dir.path());
    BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  }
  const auto other = RunSindy("record --env cartpole --episodes 2 --steps 20 --seed 8 -o '" +
                                  (dir / "c.csv").string() + "'",
                              dir.path());
  BOOST_TEST_REQUIRE(other.exit_code == 0, other.err);
  BOOST_TEST(test_util::ReadText(dir / "a.csv") == test_util::ReadText(dir / "b.csv"));
  BOOST_TEST(test_util::ReadText(dir / "a.csv") != test_util::ReadText(dir / "c.csv"));
}

// CartPole: the action column holds 0/1 and the force column the ±10 N push the dynamics saw.
// The alternating policy without exploration pushes right, left, right, ...
BOOST_AUTO_TEST_CASE(cartpole_alternating_writes_action_and_force) {
  TempDir dir;
  const auto result = RunSindy(
      "record --env cartpole --policy alternating --explore 0 --steps 30 "
      "--init-state 0,0,0,0 -o '" +
          (dir / "data.csv").string() + "'",
      dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const sysid::Table table = sysid::ReadCsv(dir / "data.csv");
  BOOST_TEST_REQUIRE(table.num_rows() == 31);  // survives 30 steps: the pushes cancel
  const Eigen::VectorXd action = Column(table, "action");
  const Eigen::VectorXd force = Column(table, "force");
  for (int k = 0; k < 30; ++k) {
    BOOST_TEST(action[k] == (k % 2 == 0 ? 1.0 : 0.0));
    BOOST_TEST(force[k] == (k % 2 == 0 ? 10.0 : -10.0));
  }
  BOOST_TEST(table.names.back() == "force");
}

// From x = 2.39 moving right, the first push ends the episode: one transition with reward 1 and
// terminated = 1, then the final state.
BOOST_AUTO_TEST_CASE(episode_stops_at_termination) {
  TempDir dir;
  const auto result = RunSindy(
      "record --env cartpole --policy alternating --explore 0 --init-state 2.39,0.6,-0.05,0.1 "
      "--json -o '" +
          (dir / "data.csv").string() + "'",
      dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const sysid::Table table = sysid::ReadCsv(dir / "data.csv");
  BOOST_TEST_REQUIRE(table.num_rows() == 2);
  BOOST_TEST(Column(table, "terminated")[0] == 1.0);
  BOOST_TEST(Column(table, "truncated")[0] == 0.0);
  BOOST_TEST(Column(table, "reward")[0] == 1.0);
  BOOST_TEST(Column(table, "x")[1] == 2.402);
  const nlohmann::json report = nlohmann::json::parse(result.out);
  BOOST_TEST(report["episodes"][0]["terminated"] == true);
  BOOST_TEST(report["episodes"][0]["steps"] == 1);
  BOOST_TEST(report["rows"] == 2);
}

BOOST_AUTO_TEST_CASE(several_episodes_continue_the_seeded_generator) {
  TempDir dir;
  const auto result =
      RunSindy("record --env mountaincar --policy sine --episodes 3 --steps 4 -o '" +
                   (dir / "data.csv").string() + "'",
               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const sysid::Table table = sysid::ReadCsv(dir / "data.csv");
  BOOST_TEST_REQUIRE(table.num_rows() == 15);  // 3 x (4 + 1)
  const Eigen::VectorXd episode = Column(table, "episode");
  const Eigen::VectorXd position = Column(table, "position");
  BOOST_TEST(episode[0] == 0.0);
  BOOST_TEST(episode[5] == 1.0);
  BOOST_TEST(episode[14] == 2.0);
  BOOST_TEST(position[0] != position[5]);           // a fresh reset draw
  BOOST_TEST(Column(table, "velocity")[5] == 0.0);  // MountainCar starts at rest
  BOOST_TEST(Column(table, "t")[4] == 4.0);         // time counted in steps
}

BOOST_AUTO_TEST_CASE(effect_changes_the_data) {
  TempDir dir;
  const std::string common = "record --env pendulum --init-state 0.3,2 --policy zero --steps 3 ";
  const auto plain = RunSindy(common + "-o '" + (dir / "plain.csv").string() + "'", dir.path());
  const auto damped = RunSindy(
      common + "--effect viscous=0.5 --effect bias=0 -o '" + (dir / "damped.csv").string() + "'",
      dir.path());
  BOOST_TEST_REQUIRE(plain.exit_code == 0, plain.err);
  BOOST_TEST_REQUIRE(damped.exit_code == 0, damped.err);
  const double plain_speed = Column(sysid::ReadCsv(dir / "plain.csv"), "theta_dot")[1];
  const double damped_speed = Column(sysid::ReadCsv(dir / "damped.csv"), "theta_dot")[1];
  // theta_dot' changes by 3 * (-0.5 * 2) * 0.05 = -0.15 (torque units in the velocity equation);
  // both values are O(1) and rounded once, so 1e-12 is ample.
  BOOST_TEST(std::abs((damped_speed - plain_speed) - (-0.15)) < 1e-12);
}

BOOST_AUTO_TEST_CASE(inverted_pendulum_records_with_mujoco) {
  TempDir dir;
  const auto result = RunSindy("record --env InvertedPendulum-v4 --steps 10 --seed 1 -o '" +
                                   (dir / "data.csv").string() + "'",
                               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const sysid::Table table = sysid::ReadCsv(dir / "data.csv");
  BOOST_TEST(table.names[3] == "x");
  BOOST_TEST(table.names[4] == "theta");
  BOOST_TEST(std::abs(Column(table, "x")[0]) <= 0.01);  // reset noise U(-0.01, 0.01)
  BOOST_TEST(Column(table, "force")[0] == 100.0 * Column(table, "action")[0]);
}

BOOST_AUTO_TEST_CASE(divergence_fails_with_exit_code_1_and_writes_nothing) {
  TempDir dir;
  const auto result = RunSindy("record --env invertedpendulum --init-state 0,0,0,5e9 -o '" +
                                   (dir / "data.csv").string() + "'",
                               dir.path());
  BOOST_TEST(result.exit_code == 1);
  BOOST_TEST(Contains(result.err, "diverged in episode 0 at step 0"));
  BOOST_TEST(Contains(result.err, "QACC"));
  BOOST_TEST(!std::filesystem::exists(dir / "data.csv"));
}

// The command is envs::Record and sysid::FormatCsv: a C++ program with the same options writes the
// same bytes.
BOOST_AUTO_TEST_CASE(writes_exactly_what_envs_record_returns) {
  TempDir dir;
  test_util::WriteText(dir / "actions.txt", "0.5\n-1.25\n2\n");
  const auto result = RunSindy(
      "record --env pendulum --episodes 2 --seed 4 --effect viscous=0.2 --actions '" +
          (dir / "actions.txt").string() + "' --json -o '" + (dir / "a.csv").string() + "'",
      dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  envs::RecordOptions options;
  options.episodes = 2;
  options.seed = 4;
  options.effects.viscous = 0.2;
  options.actions = {Eigen::VectorXd::Constant(1, 0.5), Eigen::VectorXd::Constant(1, -1.25),
                     Eigen::VectorXd::Constant(1, 2.0)};
  const envs::Recording recording = envs::Record("pendulum", options);
  BOOST_TEST(test_util::ReadText(dir / "a.csv") ==
             sysid::FormatCsv(recording.columns, recording.values));
  const nlohmann::json report = nlohmann::json::parse(result.out);
  BOOST_TEST_REQUIRE(report["episodes"].size() == 2u);
  BOOST_TEST(report["episodes"][1]["return"].get<double>() == recording.episodes[1].total_reward);

  const auto sine = RunSindy("record --env mountaincar --policy sine --period 9 --amplitude 0.8 "
                             "--steps 30 --episodes 2 --seed 11 -o '" +
                                 (dir / "b.csv").string() + "'",
                             dir.path());
  BOOST_TEST_REQUIRE(sine.exit_code == 0, sine.err);
  envs::RecordOptions sine_options;
  sine_options.steps = 30;
  sine_options.episodes = 2;
  sine_options.seed = 11;
  sine_options.exploration.kind = "sine";
  sine_options.exploration.period = 9;
  sine_options.exploration.amplitude = 0.8;
  const envs::Recording expected = envs::Record("mountaincar", sine_options);
  BOOST_TEST(test_util::ReadText(dir / "b.csv") ==
             sysid::FormatCsv(expected.columns, expected.values));
}

BOOST_AUTO_TEST_CASE(bad_usage_exits_with_2_and_names_the_fault) {
  TempDir dir;
  const std::string out = " -o '" + (dir / "x.csv").string() + "'";
  struct Case {
    std::string args;
    std::string message;
  };
  test_util::WriteText(dir / "bad.txt", "1\n0\n1, 0\n");
  test_util::WriteText(dir / "word.txt", "0.5\n  abc\n");
  const std::vector<Case> cases = {
      {"record --env cartpole", "--output is required"},
      {"record --env acrobot" + out, "unknown env 'acrobot'; the envs are CartPole-v1 (cartpole)"},
      {"record --env pendulum --effect friction=1" + out,
       "--effect friction=1: unknown effect 'friction'; the effects are viscous, coulomb, drag, "
       "deadzone, saturation, bias"},
      {"record --env cartpole --effect deadzone=0.5" + out,
       "CartPole-v1 does not support the effect 'deadzone'; its effects are viscous"},
      {"record --env pendulum --effect viscous" + out, "expected NAME=VALUE"},
      {"record --env pendulum --effect saturation=3" + out, "must be < 2 N*m"},
      {"record --env cartpole --init-state 0,0" + out,
       "--init-state '0,0': 2 values; CartPole-v1's state has 4 (x, x_dot, theta, theta_dot)"},
      {"record --env pendulum --init-state 0,x" + out, "item 2 'x' is not a finite number"},
      {"record --env cartpole --actions '" + (dir / "bad.txt").string() + "'" + out,
       "bad.txt:3:4: more than 1 value; CartPole-v1 takes 1 action value per line"},
      {"record --env pendulum --actions '" + (dir / "word.txt").string() + "'" + out,
       "word.txt:2:3: cannot parse 'abc' as a finite number"},
      {"record --env pendulum --actions '" + (dir / "missing.txt").string() + "'" + out,
       "--actions: " + (dir / "missing.txt").string() + ": cannot open the file"},
      {"record --env pendulum --steps 9 --actions '" + (dir / "word.txt").string() + "'" + out,
       "word.txt:2:3"},
      {"record --env cartpole --policy zero" + out, "--policy zero needs a continuous action"},
      {"record --env cartpole --policy greedy" + out, "--policy"},
      {"record --env cartpole --steps 0" + out, "--steps"},
      {"record --env cartpole --seed -4" + out, "--seed: must be a non-negative integer"},
  };
  for (const Case& test : cases) {
    BOOST_TEST_CONTEXT(test.args) {
      const auto result = RunSindy(test.args, dir.path());
      BOOST_TEST(result.exit_code == 2);
      BOOST_TEST(Contains(result.err, test.message));
    }
  }
  BOOST_TEST(!std::filesystem::exists(dir / "x.csv"));
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(envs_command)

BOOST_AUTO_TEST_CASE(lists_every_env_with_its_variables) {
  TempDir dir;
  const auto result = RunSindy("envs", dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  for (const char* text :
       {"CartPole-v1 (alias cartpole)", "Pendulum-v1 (alias pendulum)",
        "MountainCarContinuous-v0 (alias mountaincar)",
        "InvertedPendulum-v4 (alias invertedpendulum)", "action 0 -> force -10",
        "torque = clip(float32(action), -2, 2)", "force = 100*clip(float32(action), -3, 3)",
        "record columns: episode,step,t,x,x_dot,theta,theta_dot,action,reward,terminated,"
        "truncated,obs_0,obs_1,obs_2,obs_3,force",
        "deadzone: actuator dead band"}) {
    BOOST_TEST(Contains(result.out, text));
  }
}

BOOST_AUTO_TEST_CASE(json_describes_state_action_control_observation_and_effects) {
  TempDir dir;
  const auto result = RunSindy("envs --json", dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const nlohmann::json report = nlohmann::json::parse(result.out);
  BOOST_TEST_REQUIRE(report["envs"].size() == 4u);
  const nlohmann::json& cartpole = report["envs"][0];
  BOOST_TEST(cartpole["id"] == "CartPole-v1");
  BOOST_TEST(cartpole["action"]["type"] == "discrete");
  BOOST_TEST(cartpole["action"]["n"] == 2);
  BOOST_TEST(cartpole["control"]["column"] == "force");
  BOOST_TEST(cartpole["state"][1]["name"] == "x_dot");
  BOOST_TEST(cartpole["state"][1]["high"].is_null());  // unbounded
  BOOST_TEST(cartpole["reward_threshold"] == 475.0);
  BOOST_TEST(cartpole["effects"].size() == 5u);
  const nlohmann::json& pendulum = report["envs"][1];
  BOOST_TEST(pendulum["reward_threshold"].is_null());
  BOOST_TEST(pendulum["observation"][0]["name"] == "cos(theta)");
  BOOST_TEST(pendulum["observation"][0]["column"] == "obs_0");
  BOOST_TEST(pendulum["record_columns"].back() == "torque");
  const nlohmann::json& inverted = report["envs"][3];
  BOOST_TEST(inverted["observation_dtype"] == "float64");
  BOOST_TEST(inverted["state"][1]["name"] == "theta");
  BOOST_TEST(inverted["dt"] == 0.04);
  BOOST_TEST(inverted["effects"][0]["name"] == "viscous");
}

BOOST_AUTO_TEST_CASE(one_env_by_alias_and_unknown_names_exit_2) {
  TempDir dir;
  const auto one = RunSindy("envs mountaincar --json", dir.path());
  BOOST_TEST_REQUIRE(one.exit_code == 0, one.err);
  const nlohmann::json report = nlohmann::json::parse(one.out);
  BOOST_TEST(report["envs"].size() == 1u);
  BOOST_TEST(report["envs"][0]["id"] == "MountainCarContinuous-v0");
  const auto unknown = RunSindy("envs lunarlander", dir.path());
  BOOST_TEST(unknown.exit_code == 2);
  BOOST_TEST(Contains(unknown.err, "unknown env 'lunarlander'"));
}

BOOST_AUTO_TEST_SUITE_END()
