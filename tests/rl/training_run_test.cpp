// Tests of rl/training_run.hpp: the run's configuration file, the options it resolves to, the
// results directory, and a resumed run ending exactly as an uninterrupted one.
#include "rl/training_run.hpp"

#include <boost/test/unit_test.hpp>
#include <nlohmann/json.hpp>

#include "envs/protocol.hpp"
#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// A short Dyna-SINDy run on Pendulum-v1 with small networks (seconds), gated by the free run.
rl::RunConfig SmallRun() {
  rl::RunConfig c;
  c.env = "pendulum";
  c.agent = "dyna-sindy";
  c.seed = 4;
  c.steps = 1000;
  c.eval_interval = 500;
  c.eval_episodes = 2;
  c.hidden = {16, 16};
  c.batch_size = 32;
  c.learning_starts = 200;
  c.gate = "free-run";
  return c;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(training_run)

BOOST_AUTO_TEST_CASE(config_round_trips_through_json) {
  rl::RunConfig c = SmallRun();
  c.gamma = 0.98;
  c.exploration = "sine";
  c.library = "poly:2";
  const rl::RunConfig back = rl::ParseRunConfig(rl::RunConfigJson(c), "config.json");
  BOOST_TEST(back.env == c.env);
  BOOST_TEST(back.seed == c.seed);
  BOOST_TEST(back.hidden == c.hidden);
  BOOST_TEST(*back.gamma == 0.98);
  BOOST_TEST(*back.exploration == "sine");
  BOOST_TEST(*back.library == "poly:2");
  BOOST_TEST(*back.learning_starts == 200);
  BOOST_TEST(back.gate == "free-run");
  BOOST_TEST(!back.target_entropy);
  BOOST_CHECK_EXCEPTION(rl::ParseRunConfig("{\"env\": 1}", "dir/config.json"), std::runtime_error,
                        MessageContains("dir/config.json: "));
}

// Unset options take the per-env defaults; a config from before a key existed takes the value
// the run used then; "resolved" wins over a newer binary's defaults.
BOOST_AUTO_TEST_CASE(unset_options_resolve_per_env) {
  const std::unique_ptr<envs::Env> env = envs::MakeEnv("MountainCarContinuous-v0");
  rl::RunConfig c;
  c.env = env->spec().id;
  const rl::TrainOptions defaults = rl::EnvTrainOptions(env->spec(), rl::AgentKind::kDynaSindy);
  const rl::TrainOptions o = rl::ResolveOptions(c, env->spec());
  BOOST_TEST(o.learning_starts == defaults.learning_starts);
  BOOST_TEST(o.dyna.exploration.kind == defaults.dyna.exploration.kind);
  nlohmann::json old = nlohmann::json::parse(rl::RunConfigJson(c));
  old.erase("exploration");
  old.erase("gate");
  old["resolved"] = {{"learning_starts", 77}};
  const rl::RunConfig back = rl::ParseRunConfig(old.dump(), "config.json");
  BOOST_TEST(*back.exploration == "random");
  BOOST_TEST(back.gate == "free-run");
  BOOST_TEST(*back.learning_starts == 77);
}

// The return threshold: unset, the protocol table's (Pendulum-v1's −200 included), recorded in
// "resolved" so that a resumed run keeps it; a config from before it was recorded keeps what unset
// meant then, Gymnasium's reward_threshold, and on Pendulum-v1 (none) its --real-when-solved,
// which could never fire, stays off.
BOOST_AUTO_TEST_CASE(unset_return_threshold_is_the_protocol_tables) {
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const envs::EnvSpec& spec = envs::GetTask(protocol.env_id).spec();
    rl::RunConfig c;
    c.env = protocol.env_id;
    c.real_when_solved = true;
    BOOST_TEST(*rl::ResolveOptions(c, spec).return_threshold == protocol.comparison_threshold);
    nlohmann::json config = nlohmann::json::parse(rl::RunConfigJson(c));
    config["resolved"] = {{"return_threshold", 12.5}};
    const rl::RunConfig resolved = rl::ParseRunConfig(config.dump(), "config.json");
    BOOST_TEST(*resolved.return_threshold == 12.5);
    BOOST_TEST(resolved.real_when_solved);
    config["resolved"] = nlohmann::json::object();  // written before the key existed
    const rl::RunConfig old = rl::ParseRunConfig(config.dump(), "config.json");
    BOOST_TEST((old.return_threshold == protocol.return_threshold), protocol.env_id);
    BOOST_TEST(old.real_when_solved == protocol.return_threshold.has_value(), protocol.env_id);
  }
}

BOOST_AUTO_TEST_CASE(bad_options_name_themselves) {
  const std::unique_ptr<envs::Env> env = envs::MakeEnv("Pendulum-v1");
  rl::RunConfig c = SmallRun();
  c.agent = "ppo";
  BOOST_CHECK_EXCEPTION(rl::ResolveOptions(c, env->spec()), std::invalid_argument,
                        MessageContains("--agent 'ppo'"));
  c = SmallRun();
  c.gate = "maybe";
  BOOST_CHECK_EXCEPTION(rl::ResolveOptions(c, env->spec()), std::invalid_argument,
                        MessageContains("--gate 'maybe'"));
  c = SmallRun();
  c.library = "poly:2:nothing";
  BOOST_CHECK_THROW(rl::ResolveOptions(c, env->spec()), std::invalid_argument);
  c = SmallRun();
  c.agent = "sac";
  c.exploration = "sine";
  BOOST_CHECK_EXCEPTION(rl::ResolveOptions(c, env->spec()), std::invalid_argument,
                        MessageContains("--exploration applies to dyna-sindy only"));
  // The validation gate must be supplied by the caller.
  test_util::TempDir dir("sindy_training_run");
  c = SmallRun();
  c.gate = "validation";
  BOOST_CHECK_EXCEPTION(rl::TrainingRun::Start(dir.path() / "run", c), std::invalid_argument,
                        MessageContains("no validation gate was supplied"));
  BOOST_TEST(!std::filesystem::exists(dir.path() / "run"));
}

// The rl-zoo preset: the zoo's SAC for Pendulum-v1 and MountainCarContinuous-v0 (what
// rl::RlZooSacOptions says, the source's values written out here as well), recorded in
// config.json; refused for other agents and for envs without zoo settings.
BOOST_AUTO_TEST_CASE(rl_zoo_hyperparameters_are_the_zoos) {
  const envs::EnvSpec& car = envs::GetTask("MountainCarContinuous-v0").spec();
  rl::RunConfig c;
  c.env = car.id;
  c.agent = "sac";
  c.hyperparameters = "rl-zoo";
  const rl::TrainOptions o = rl::ResolveOptions(c, car);
  BOOST_TEST(o.sac.use_sde);
  BOOST_TEST(o.sac.log_std_init == -3.67);
  BOOST_TEST(o.sac.hidden == (std::vector<int>{64, 64}), boost::test_tools::per_element());
  BOOST_TEST(o.sac.batch_size == 512);
  BOOST_TEST(o.sac.gamma == 0.9999);
  BOOST_TEST(o.sac.tau == 0.01);
  BOOST_TEST(!o.sac.auto_entropy);
  BOOST_TEST(o.sac.initial_alpha == 0.1);
  BOOST_TEST(o.sac.learning_rate == 3e-4);
  BOOST_TEST(o.replay_capacity == 50000);
  BOOST_TEST(o.train_frequency == 32);
  BOOST_TEST(o.updates_per_step == 32);
  BOOST_TEST(o.learning_starts == 0);
  BOOST_TEST(o.total_steps == 50000);  // the zoo's n_timesteps, unless given
  c.steps = 777;
  BOOST_TEST(rl::ResolveOptions(c, car).total_steps == 777);
  c.steps.reset();
  const envs::EnvSpec& pendulum = envs::GetTask("Pendulum-v1").spec();
  c.env = pendulum.id;
  const rl::TrainOptions p = rl::ResolveOptions(c, pendulum);
  BOOST_TEST(p.sac.learning_rate == 1e-3);
  BOOST_TEST(p.learning_starts == 100);
  BOOST_TEST(!p.sac.use_sde);
  BOOST_TEST(p.train_frequency == 1);
  BOOST_TEST(p.updates_per_step == 1);
  BOOST_TEST(p.sac.hidden == (std::vector<int>{256, 256}), boost::test_tools::per_element());
  const rl::RunConfig back = rl::ParseRunConfig(rl::RunConfigJson(c), "config.json");
  BOOST_TEST(back.hyperparameters == "rl-zoo");
  nlohmann::json old = nlohmann::json::parse(rl::RunConfigJson(c));
  old.erase("hyperparameters");  // configs from before the preset
  BOOST_TEST(rl::ParseRunConfig(old.dump(), "config.json").hyperparameters == "default");

  c.agent = "dyna-sindy";
  BOOST_CHECK_EXCEPTION(rl::ResolveOptions(c, pendulum), std::invalid_argument,
                        MessageContains("for --agent sac"));
  c.agent = "sac";
  c.env = "CartPole-v1";
  BOOST_CHECK_EXCEPTION(rl::ResolveOptions(c, envs::GetTask("CartPole-v1").spec()),
                        std::invalid_argument, MessageContains("no rl-baselines3-zoo SAC settings"));
  c.env = pendulum.id;
  c.hyperparameters = "tuned";
  BOOST_CHECK_EXCEPTION(rl::ResolveOptions(c, pendulum), std::invalid_argument,
                        MessageContains("--hyperparameters 'tuned'"));
}

// Unset, --steps is the protocol's run length for the env and agent (the sweep's budgets), and a
// resumed run keeps what it resolved to.
BOOST_AUTO_TEST_CASE(unset_steps_are_the_protocols_run_lengths) {
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const envs::EnvSpec& spec = envs::GetTask(protocol.env_id).spec();
    rl::RunConfig c;
    c.env = protocol.env_id;
    c.agent = "dyna-sindy";
    BOOST_TEST(rl::ResolveOptions(c, spec).total_steps == protocol.dyna_steps, protocol.env_id);
    c.agent = "sac";
    BOOST_TEST(rl::ResolveOptions(c, spec).total_steps == protocol.sac_steps, protocol.env_id);
    if (protocol.mbpo_steps > 0) {
      c.agent = "mbpo";
      BOOST_TEST(rl::ResolveOptions(c, spec).total_steps == protocol.mbpo_steps, protocol.env_id);
    }
  }
  BOOST_TEST(envs::Protocol("CartPole-v1").dyna_steps == 60000);
  nlohmann::json config = nlohmann::json::parse(rl::RunConfigJson(rl::RunConfig{}));
  BOOST_TEST(config["steps"].is_null());
  config["env"] = "pendulum";
  config["resolved"] = {{"steps", 1234}};
  BOOST_TEST(*rl::ParseRunConfig(config.dump(), "config.json").steps == 1234);
}

// Interrupted after two episodes, then resumed from the checkpoint: the same learning curve and
// model as the uninterrupted run, bit for bit (every random choice is in the checkpoint).
BOOST_AUTO_TEST_CASE(resumed_run_ends_as_the_uninterrupted_one) {
  test_util::TempDir dir("sindy_training_run");
  rl::TrainingRun whole = rl::TrainingRun::Start(dir.path() / "whole", SmallRun());
  BOOST_TEST(rl::ToString(whole.Run()) == std::string("finished"));

  {
    rl::TrainingRun first = rl::TrainingRun::Start(dir.path() / "split", SmallRun());
    std::atomic<bool> stop{false};
    int episodes = 0;
    const rl::TrainStatus status =
        first.Run(&stop, [&](const rl::Progress&) { stop.store(++episodes >= 2); });
    BOOST_TEST(rl::ToString(status) == std::string("stopped"));
  }
  BOOST_CHECK_EXCEPTION(rl::TrainingRun::Start(dir.path() / "split", SmallRun()),
                        std::invalid_argument, MessageContains("holds a training run already"));
  rl::TrainingRun second = rl::TrainingRun::Resume(dir.path() / "split");
  BOOST_TEST(second.resumed_from_checkpoint());
  BOOST_TEST(rl::ToString(second.Run()) == std::string("finished"));

  const auto& a = whole.trainer().curve();
  const auto& b = second.trainer().curve();
  BOOST_REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    BOOST_TEST(a[i].real_steps == b[i].real_steps);
    BOOST_TEST(a[i].return_mean == b[i].return_mean);
  }
  for (const char* file : {"config.json", "summary.json", "learning_curve.csv",
                           "learning_curve.gp", "checkpoint.bin", "model.json"}) {
    BOOST_TEST(std::filesystem::exists(dir.path() / "split" / file), file);
  }
  BOOST_TEST(test_util::ReadText(dir.path() / "whole" / "model.json") ==
             test_util::ReadText(dir.path() / "split" / "model.json"));
  const nlohmann::json summary =
      nlohmann::json::parse(test_util::ReadText(dir.path() / "split" / "summary.json"));
  BOOST_TEST(summary["env"] == "Pendulum-v1");
  BOOST_TEST(summary["status"] == "finished");
  BOOST_TEST(summary["real_steps"] == whole.Summary(rl::TrainStatus::kFinished).real_steps);
}

BOOST_AUTO_TEST_SUITE_END()
