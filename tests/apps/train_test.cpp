// `sindy train`, run as a user runs it: the output directory of the contract, resume after an
// interruption to the same result, the validation gate's refusal, and bad input.
#include <boost/test/unit_test.hpp>

#include <vector>
#include <cmath>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>

#include "envs/protocol.hpp"
#include "rl/training_run.hpp"
#include "rl/metrics.hpp"
#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "test_util.hpp"
#include "validation/accuracy.hpp"

namespace {

using test_util::Contains;
using test_util::Quote;

using test_util::ReadText;
using test_util::RunSindy;
using test_util::TempDir;
using test_util::WriteText;

// Tiny networks and budgets: the point is the plumbing, not the policy.
const std::string kSmall =
    " --steps 400 --hidden 16,16 --batch-size 32 --eval-interval 200 --eval-episodes 2"
    " --learning-starts 100 --model-episodes 1";

// The learning curves of two run directories agree exactly but for the wall-clock column.
void CheckSameCurve(const std::filesystem::path& a_dir, const std::filesystem::path& b_dir) {
  const sysid::Table a = sysid::ReadCsv((a_dir / "learning_curve.csv").string());
  const sysid::Table b = sysid::ReadCsv((b_dir / "learning_curve.csv").string());
  BOOST_TEST_REQUIRE(a.values.rows() == b.values.rows());
  BOOST_TEST((a.values.leftCols(4) - b.values.leftCols(4)).cwiseAbs().maxCoeff() == 0.0);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(train)

BOOST_AUTO_TEST_CASE(writes_the_results_of_the_contract) {
  TempDir dir;
  const auto out = dir / "run";
  const auto result =
      RunSindy("train --env pendulum --agent dyna-sindy --seed 3 --out " + Quote(out) + kSmall,
               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const auto summary = nlohmann::json::parse(ReadText(out / "summary.json"));
  for (const char* key : {"env", "agent", "seed", "threshold", "real_steps_to_threshold",
                          "real_steps_to_stay_solved", "final_return_mean", "final_return_std",
                          "real_steps", "gate", "gate_real_steps", "model_steps",
                          "wall_seconds"}) {
    BOOST_TEST(summary.contains(key), key);
  }
  BOOST_TEST(summary["env"] == "Pendulum-v1");
  BOOST_TEST(summary["agent"] == "dyna-sindy");
  // Gymnasium gives Pendulum-v1 no reward_threshold; train compares with the protocol table's
  // −200, as the sweep does, and its real steps to threshold are the first curve point there.
  BOOST_TEST(summary["threshold"].get<double>() ==
             envs::Protocol("Pendulum-v1").comparison_threshold);
  // The validation gate's real steps are the run's: those CheckModel takes on this model with
  // the run's seed (its fresh test rollouts), counted in real_steps and in the curve.
  BOOST_TEST(summary["gate"] == "validation");
  validation::ValidationOptions gate_options;
  gate_options.seed = 3;
  const long gate_steps =
      validation::CheckModel(sysid::SparseModel::Load(out / "model.json"), "Pendulum-v1",
                             gate_options).real_steps;
  BOOST_TEST(gate_steps > 0);
  BOOST_TEST(summary["gate_real_steps"].get<long>() == gate_steps);
  const long r = envs::Protocol("Pendulum-v1").rollout_steps;
  // R exploration steps, the gate's steps, plus the real episodes the --model-episodes 1 schedule
  // runs: the 400 training steps split between model and real steps.
  BOOST_TEST(summary["model_steps"].get<long>() + summary["real_steps"].get<long>() - r -
                 gate_steps == 400);
  const sysid::Table curve = sysid::ReadCsv((out / "learning_curve.csv").string());
  const std::vector<std::string> columns{"real_steps", "model_steps", "return_mean", "return_std",
                                         "wall_seconds"};
  BOOST_TEST(curve.names == columns, boost::test_tools::per_element());
  BOOST_TEST(curve.values.rows() == 3);  // at 0, 200 and 400 training steps
  // The curve is shifted right by the SINDy data and the gate's real steps.
  BOOST_TEST(curve.values(0, 0) == static_cast<double>(r + gate_steps));
  BOOST_TEST(Contains(result.out, std::to_string(gate_steps) + " of them the validation gate's"));
  // The first crossing and the stays-solved point of the curve (rl/metrics.hpp; tested on
  // hand-made curves in tests/rl/metrics_test.cpp), or null.
  std::vector<double> returns;
  for (long i = 0; i < curve.values.rows(); ++i) returns.push_back(curve.values(i, 2));
  const rl::ThresholdCrossings crossings =
      rl::FindThresholdCrossings(returns, summary["threshold"].get<double>());
  const auto steps_at = [&](const std::optional<std::size_t>& point) {
    return point ? nlohmann::json(static_cast<long>(curve.values(static_cast<long>(*point), 0)))
                 : nlohmann::json();
  };
  BOOST_TEST(summary["real_steps_to_threshold"] == steps_at(crossings.first_crossing));
  BOOST_TEST(summary["real_steps_to_stay_solved"] == steps_at(crossings.stays_solved));
  for (const char* file : {"config.json", "model.json", "model_validation.txt", "checkpoint.bin",
                           "learning_curve.gp"}) {
    BOOST_TEST(std::filesystem::exists(out / file), file);
  }
  BOOST_TEST(Contains(ReadText(out / "model_validation.txt"), "accepted"));
  BOOST_TEST(Contains(ReadText(out / "model.json"), "sin(theta)"));
}

// `sindy validate` fits R real steps and `sindy train` collects R real steps of SINDy data: the
// same R per env, the protocol table's (envs::EnvProtocol::rollout_steps), read from what each
// command reports (validate's "rollout_steps", train's resolved "exploration_steps" and the real
// steps its SINDy rollout took before the first evaluation).
BOOST_AUTO_TEST_CASE(validate_and_train_use_the_same_r_per_env) {
  TempDir dir;
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const auto validated = RunSindy("validate --env " + protocol.env_id + " --json", dir.path());
    BOOST_TEST_REQUIRE(validated.exit_code == 0, validated.err);
    const long validate_r =
        nlohmann::json::parse(validated.out)["envs"][protocol.env_id]["rollout_steps"].get<long>();
    const auto out = dir / protocol.env_id;
    const auto trained = RunSindy("train --env " + protocol.env_id +
                                      " --agent dyna-sindy --gate none --steps 1 --hidden 8 "
                                      "--eval-episodes 1 --out " + Quote(out),
                                  dir.path());
    BOOST_TEST_REQUIRE(trained.exit_code == 0, trained.err);
    const auto config = nlohmann::json::parse(ReadText(out / "config.json"));
    const long train_r = config["resolved"]["exploration_steps"].get<long>();
    BOOST_TEST(validate_r == protocol.rollout_steps, protocol.env_id);
    BOOST_TEST(train_r == validate_r, protocol.env_id);
    // The SINDy rollout ran R steps (the cart-poles' balance pushes keep the pole up for all of
    // them), and --gate none takes no real step.
    const sysid::Table curve = sysid::ReadCsv((out / "learning_curve.csv").string());
    BOOST_TEST(curve.values(0, 0) == static_cast<double>(train_r), protocol.env_id);
  }
}

// An interrupted run resumed from its checkpoint ends with the learning curve and step counts of
// the uninterrupted run (wall times aside).
BOOST_AUTO_TEST_CASE(resume_continues_to_the_uninterrupted_result) {
  TempDir dir;
  const auto whole = dir / "whole";
  const auto parts = dir / "parts";
  const std::string common = "train --env pendulum --agent dyna-sindy --seed 5" + kSmall;
  BOOST_TEST_REQUIRE(RunSindy(common + " --out " + Quote(whole), dir.path()).exit_code == 0);
  const auto stopped =
      RunSindy(common + " --out " + Quote(parts) + " --stop-after-episodes 2", dir.path());
  BOOST_TEST_REQUIRE(stopped.exit_code == 1, stopped.err);
  BOOST_TEST(Contains(stopped.err, "--resume"));
  // A second run into the same directory must not overwrite it.
  const auto again = RunSindy(common + " --out " + Quote(parts), dir.path());
  BOOST_TEST(again.exit_code == 2);
  BOOST_TEST(Contains(again.err, "--resume"));
  const auto resumed = RunSindy("train --resume " + Quote(parts), dir.path());
  BOOST_TEST_REQUIRE(resumed.exit_code == 0, resumed.err);

  CheckSameCurve(whole, parts);
  const auto sa = nlohmann::json::parse(ReadText(whole / "summary.json"));
  const auto sb = nlohmann::json::parse(ReadText(parts / "summary.json"));
  BOOST_TEST(sa["real_steps"] == sb["real_steps"]);
  BOOST_TEST(sa["model_steps"] == sb["model_steps"]);
  BOOST_TEST(sa["final_return_mean"] == sb["final_return_mean"]);
}

// A checkpoint carries a crc32 over its body: one flipped byte, or a truncation, is refused with
// exit 2 naming the file, and the run directory is left as it was (the user can rerun).
BOOST_AUTO_TEST_CASE(a_corrupted_checkpoint_is_refused_not_resumed) {
  TempDir dir;
  const auto run = dir / "run";
  const auto stopped = RunSindy("train --env pendulum --agent dyna-sindy --seed 5" + kSmall +
                                    " --out " + Quote(run) + " --stop-after-episodes 2",
                                dir.path());
  BOOST_TEST_REQUIRE(stopped.exit_code == 1, stopped.err);
  const std::string good = ReadText(run / "checkpoint.bin");
  BOOST_TEST_REQUIRE(good.size() > 100u);
  std::string flipped = good;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x10);
  for (const std::string& bad : {flipped, good.substr(0, good.size() - 7)}) {
    WriteText(run / "checkpoint.bin", bad);
    const auto resumed = RunSindy("train --resume " + Quote(run), dir.path());
    BOOST_TEST(resumed.exit_code == 2, resumed.err);
    BOOST_TEST(Contains(resumed.err, "checkpoint.bin: corrupt checkpoint"));
    BOOST_TEST(ReadText(run / "checkpoint.bin") == bad);  // not replaced by a fresh start
  }
  // The intact checkpoint resumes.
  WriteText(run / "checkpoint.bin", good);
  BOOST_TEST(RunSindy("train --resume " + Quote(run), dir.path()).exit_code == 0);
}

// A run directory written before --exploration and --warmup-correlation existed (its config.json
// lacks them and the "resolved" block) resumes with the behaviour of its time, random exploration,
// independent warm-up draws and discrete SAC's own target entropy 0.98 ln 2, not with today's
// cart-pole defaults (balance, 0.7 ln 2): with no checkpoint it restarts and must end exactly as a
// fresh run with those settings given explicitly (17 digits: the same double).
BOOST_AUTO_TEST_CASE(old_config_resumes_with_the_settings_of_its_time) {
  TempDir dir;
  const auto fresh = dir / "fresh";
  const auto old = dir / "old";
  const std::string common =
      "train --env cartpole --agent dyna-sindy --seed 3 --gate none --gamma 0.99" + kSmall;
  std::ostringstream agent_entropy;
  agent_entropy << std::setprecision(17) << 0.98 * std::log(2.0);
  BOOST_TEST_REQUIRE(RunSindy(common + " --exploration random --warmup-correlation 0" +
                                  " --target-entropy " + agent_entropy.str() + " --out " +
                                  Quote(fresh), dir.path()).exit_code == 0);
  const auto stopped =
      RunSindy(common + " --out " + Quote(old) + " --stop-after-episodes 1", dir.path());
  BOOST_TEST_REQUIRE(stopped.exit_code == 1, stopped.err);
  auto config = nlohmann::json::parse(ReadText(old / "config.json"));
  BOOST_TEST(config["resolved"]["exploration"] == "balance");  // today's default for cart-poles
  BOOST_TEST(config["resolved"]["target_entropy"].get<double>() == 0.7 * std::log(2.0));
  config.erase("exploration");
  config.erase("warmup_correlation");
  config.erase("resolved");
  sysid::WriteFileAtomically(old / "config.json", config.dump(2));
  std::filesystem::remove(old / "checkpoint.bin");
  const auto resumed = RunSindy("train --resume " + Quote(old), dir.path());
  BOOST_TEST_REQUIRE(resumed.exit_code == 0, resumed.err);
  CheckSameCurve(fresh, old);
  BOOST_TEST(nlohmann::json::parse(ReadText(fresh / "summary.json"))["real_steps"] ==
             nlohmann::json::parse(ReadText(old / "summary.json"))["real_steps"]);

  // The entropy temperature at the end tells the target entropies apart (the learning curves of
  // runs this short may not): the resumed run's is the fresh one's, today's default gives another.
  const auto today = dir / "today";
  BOOST_TEST_REQUIRE(RunSindy(common + " --exploration random --warmup-correlation 0 --out " +
                                  Quote(today), dir.path()).exit_code == 0);
  const auto alpha = [](const std::filesystem::path& run) {
    return nlohmann::json::parse(ReadText(run / "summary.json"))["final_alpha"].get<double>();
  };
  BOOST_TEST(alpha(old) == alpha(fresh));
  BOOST_TEST(alpha(today) != alpha(fresh));
  BOOST_TEST(nlohmann::json::parse(ReadText(old / "summary.json"))["target_entropy"].get<double>()
             == 0.98 * std::log(2.0));

  // A "resolved" block from before the target entropy was recorded (runs of commit 01dc40c):
  // the other resolved settings hold, the target entropy is the agent's own.
  const auto fresh2 = dir / "fresh2";
  const auto old2 = dir / "old2";
  BOOST_TEST_REQUIRE(RunSindy(common + " --target-entropy " + agent_entropy.str() + " --out " +
                                  Quote(fresh2), dir.path()).exit_code == 0);
  BOOST_TEST_REQUIRE(RunSindy(common + " --out " + Quote(old2) + " --stop-after-episodes 1",
                              dir.path()).exit_code == 1);
  config = nlohmann::json::parse(ReadText(old2 / "config.json"));
  config["resolved"].erase("target_entropy");
  sysid::WriteFileAtomically(old2 / "config.json", config.dump(2));
  std::filesystem::remove(old2 / "checkpoint.bin");
  const auto resumed2 = RunSindy("train --resume " + Quote(old2), dir.path());
  BOOST_TEST_REQUIRE(resumed2.exit_code == 0, resumed2.err);
  CheckSameCurve(fresh2, old2);
  BOOST_TEST(alpha(old2) == alpha(fresh2));
}

// --resume continues with the options of the run's config.json; another option next to it is an
// error naming it, before anything is written (exit 2). --stop-after-episodes and --json may go
// with it.
BOOST_AUTO_TEST_CASE(resume_refuses_other_options) {
  TempDir dir;
  const auto out = dir / "run";
  BOOST_TEST_REQUIRE(RunSindy("train --env pendulum --agent sac --seed 1 --out " + Quote(out) +
                                  kSmall + " --stop-after-episodes 1",
                              dir.path()).exit_code == 1);
  const std::string config = ReadText(out / "config.json");
  // The agent's own default target entropy is recorded by value: −|A| for Pendulum's one action.
  BOOST_TEST(nlohmann::json::parse(config)["resolved"]["target_entropy"].get<double>() == -1.0);
  const auto refused = RunSindy("train --resume " + Quote(out) + " --target-entropy 0.5", dir.path());
  BOOST_TEST(refused.exit_code == 2);
  BOOST_TEST(Contains(refused.err, "--target-entropy cannot be given with --resume"));
  BOOST_TEST(ReadText(out / "config.json") == config);
  const auto resumed = RunSindy("train --resume " + Quote(out) + " --json", dir.path());
  BOOST_TEST_REQUIRE(resumed.exit_code == 0, resumed.err);
  BOOST_TEST(nlohmann::json::parse(resumed.out)["status"] == "finished");
}

BOOST_AUTO_TEST_CASE(sac_agent_trains_on_the_real_env_only) {
  TempDir dir;
  const auto out = dir / "sac";
  const auto result = RunSindy(
      "train --env pendulum --agent sac --seed 1 --json --out " + Quote(out) + kSmall, dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const auto summary = nlohmann::json::parse(result.out);
  BOOST_TEST(summary["real_steps"] == 400);
  BOOST_TEST(summary["model_steps"] == 0);
  BOOST_TEST(!std::filesystem::exists(out / "model.json"));
}

// CartPole has Discrete actions: discrete SAC (Christodoulou 2019), and the env's threshold.
BOOST_AUTO_TEST_CASE(cartpole_trains_with_discrete_sac) {
  TempDir dir;
  const auto out = dir / "cartpole";
  const auto result = RunSindy(
      "train --env cartpole --agent sac --seed 2 --json --out " + Quote(out) + kSmall, dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const auto summary = nlohmann::json::parse(result.out);
  BOOST_TEST(summary["env"] == "CartPole-v1");
  BOOST_TEST(summary["threshold"] == 475.0);
  BOOST_TEST(summary["real_steps"] == 400);
  // Discrete SAC ran: its entropy target is the CartPole setting 0.7·ln|A| = 0.7·ln 2 (a
  // continuous SAC's would be −dim(A) = −1), and its temperature was tuned away from the initial
  // 1 by the 300 updates after --learning-starts 100.
  BOOST_TEST(std::abs(summary["target_entropy"].get<double>() - 0.7 * std::log(2.0)) < 1e-12);
  BOOST_TEST(std::abs(summary["final_alpha"].get<double>() - 1.0) > 1e-3);
  // Evaluated at 0, 200 and 400 real steps (--eval-interval 200), with finite returns.
  std::istringstream curve(ReadText(out / "learning_curve.csv"));
  std::string line;
  std::getline(curve, line);
  std::vector<long> steps;
  while (std::getline(curve, line)) {
    steps.push_back(std::stol(line.substr(0, line.find(','))));
    const std::string rest = line.substr(line.find(',') + 1);
    const double ret = std::stod(rest.substr(rest.find(',') + 1));
    BOOST_TEST(std::isfinite(ret));
    BOOST_TEST(ret >= 1.0);  // CartPole pays 1 per step and an episode has at least one
  }
  BOOST_TEST(steps == (std::vector<long>{0, 200, 400}));
  // And it learns: 2,000 real steps at 64×64 take the deterministic policy from 9.5 steps (it
  // pushes one way) to 261 (seeds 5 and 7: 351 and 222). A uniformly random policy balances about
  // 22 steps; 100 is well above it and well below what these runs reach.
  const auto longer = RunSindy("train --env cartpole --agent sac --seed 2 --steps 2000 --hidden "
                               "64,64 --eval-interval 1000 --eval-episodes 5 --learning-starts "
                               "100 --json --out " + Quote(dir / "longer"),
                               dir.path());
  BOOST_TEST_REQUIRE(longer.exit_code == 0, longer.err);
  const auto learned = nlohmann::json::parse(longer.out);
  BOOST_TEST(learned["final_return_mean"].get<double>() > 100.0);
}

// A free-run gate no model can pass (fit >= 101%) refuses: exit 1, nothing trained, the report
// says why; --force-unvalidated trains and marks the model as unvalidated.
BOOST_AUTO_TEST_CASE(free_run_gate_refusal_is_a_method_failure_unless_forced) {
  TempDir dir;
  const auto out = dir / "refused";
  const std::string common =
      "train --env pendulum --agent dyna-sindy --seed 3 --gate free-run --gate-min-fit 101" +
      kSmall;
  const auto refused = RunSindy(common + " --out " + Quote(out), dir.path());
  BOOST_TEST(refused.exit_code == 1);
  BOOST_TEST(Contains(refused.err, "validation gate refused"));
  BOOST_TEST(Contains(ReadText(out / "model_validation.txt"), "rejected"));
  const auto summary = nlohmann::json::parse(ReadText(out / "summary.json"));
  BOOST_TEST(summary["model_steps"] == 0);
  BOOST_TEST(summary["status"] == "model_rejected");

  const auto forced_out = dir / "forced";
  const auto forced =
      RunSindy(common + " --force-unvalidated --out " + Quote(forced_out), dir.path());
  BOOST_TEST_REQUIRE(forced.exit_code == 0, forced.err);
  BOOST_TEST(Contains(forced.out, "UNVALIDATED"));
  BOOST_TEST(Contains(ReadText(forced_out / "model_validation.txt"), "NOT validated"));
  BOOST_TEST(nlohmann::json::parse(ReadText(forced_out / "summary.json"))["model_forced"] == true);
}

// The default gate is the validation library's (the checks of sindy validate). The paper's
// Pendulum fit on 20 random steps recovers the true discrete model (to rounding), so it passes; a
// linear library cannot contain sin(theta), so its model misses true terms and is refused with
// that reason; --force trains on it anyway and says so.
BOOST_AUTO_TEST_CASE(validation_gate_accepts_the_true_model_and_refuses_a_wrong_library) {
  TempDir dir;
  const auto good = dir / "good";
  const std::string common = "train --env pendulum --agent dyna-sindy --seed 3" + kSmall;
  const auto accepted = RunSindy(common + " --out " + Quote(good), dir.path());
  BOOST_TEST_REQUIRE(accepted.exit_code == 0, accepted.err);
  BOOST_TEST(Contains(ReadText(good / "model_validation.txt"),
                      "accepted by the validation gate"));
  BOOST_TEST(nlohmann::json::parse(ReadText(good / "config.json"))["gate"] == "validation");

  const auto bad = dir / "linear";
  const auto refused = RunSindy(common + " --library poly:1 --out " + Quote(bad), dir.path());
  BOOST_TEST(refused.exit_code == 1);
  BOOST_TEST(Contains(refused.err, "rejected by the validation gate"));
  BOOST_TEST(Contains(refused.err, "missed"));
  BOOST_TEST(Contains(refused.err, "--force"));
  BOOST_TEST(nlohmann::json::parse(ReadText(bad / "summary.json"))["model_steps"] == 0);

  const auto forced = RunSindy(common + " --library poly:1 --force --out " + Quote(dir / "forced"),
                               dir.path());
  BOOST_TEST_REQUIRE(forced.exit_code == 0, forced.err);
  BOOST_TEST(Contains(forced.out, "UNVALIDATED"));

  // --gate none accepts the same model without checks.
  const auto unchecked =
      RunSindy(common + " --library poly:1 --gate none --out " + Quote(dir / "none"), dir.path());
  BOOST_TEST_REQUIRE(unchecked.exit_code == 0, unchecked.err);
  BOOST_TEST(Contains(ReadText(dir / "none" / "model_validation.txt"), "--gate none"));
}

// Seed 5's 20 random Pendulum steps leave the paper's library rank-deficient (rank 15 of 18):
// the paper's STLSQ keeps spurious collinear terms and the validation gate refuses its model,
// while best-subset selection (the default) recovers the 7 true terms and is accepted.
BOOST_AUTO_TEST_CASE(best_subset_fit_passes_the_gate_where_stlsq_does_not) {
  TempDir dir;
  const std::string common = "train --env pendulum --agent dyna-sindy --seed 5" + kSmall;
  const auto stlsq = RunSindy(common + " --fit stlsq --out " + Quote(dir / "stlsq"), dir.path());
  BOOST_TEST(stlsq.exit_code == 1);
  BOOST_TEST(Contains(stlsq.err, "spurious"));
  const auto subset = RunSindy(common + " --out " + Quote(dir / "subset"), dir.path());
  BOOST_TEST_REQUIRE(subset.exit_code == 0, subset.err);
  const std::string report = ReadText(dir / "subset" / "model_validation.txt");
  BOOST_TEST(Contains(report, "best-subset selection"));
  BOOST_TEST(Contains(report, "7 true terms found, none spurious or missed"));
}

BOOST_AUTO_TEST_CASE(bad_input_exits_2_naming_the_option) {
  TempDir dir;
  const auto out = Quote(dir / "x");
  auto r = RunSindy("train --env nowhere --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--env"));
  r = RunSindy("train --env pendulum --agent ppo --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--agent 'ppo'"));
  r = RunSindy("train --env pendulum --tau 0 --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "SacOptions::tau"));
  r = RunSindy("train --env pendulum --gate strict --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--gate 'strict'"));
  r = RunSindy("train --env pendulum --fit lasso --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--fit 'lasso'"));
  r = RunSindy("train --env pendulum --hidden 0 --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "SacOptions::hidden"));
  r = RunSindy("train --resume " + Quote(dir / "missing"), dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "config.json"));
  r = RunSindy("train", dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--env is required"));
  // The rl-zoo preset sets the networks, rates and loop: naming one of them next to it is an error.
  // Every setting the preset replaces (rl::RlZooPresetSettings), each with a value the option
  // itself accepts, so that only the conflict can refuse it.
  for (const rl::PresetSetting& setting : rl::RlZooPresetSettings()) {
    const std::string option = setting.option;
    const std::string value = option == "--hidden" ? "64,64"
                              : option == "--gamma" || option == "--tau" || option == "--lr"
                                  ? "0.5"
                                  : option == "--target-entropy" ? "-1"
                                                                 : "512";
    r = RunSindy("train --env pendulum --agent sac --hyperparameters rl-zoo " + option + " " +
                     value + " --out " + out,
                 dir.path());
    BOOST_TEST(r.exit_code == 2, option);
    BOOST_TEST(Contains(r.err, option + " cannot be given with the rl-zoo hyperparameters"),
               r.err);
  }
  r = RunSindy("train --env cartpole --agent sac --hyperparameters rl-zoo --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "no rl-baselines3-zoo SAC settings for CartPole-v1"));
  r = RunSindy("train --env cartpole --agent mbpo --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "needs a Box action space"));
  BOOST_TEST(!std::filesystem::exists(dir / "x"));
}

BOOST_AUTO_TEST_SUITE_END()
