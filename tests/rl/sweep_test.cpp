// Tests of rl/sweep.hpp, the aggregation of `sindy sweep`: summary statistics (medians and
// quartiles by linear interpolation, population std), per env and group real steps to threshold,
// reached and not-reached counts, runs not finished counted apart, the speedup and its lower
// bound, dyna-sindy against mbpo (ratio, lower bound, undefined), the tuned "sac (rl-zoo)" as the
// baseline over the untuned sac, updates and model parameters per group, summaries without the
// newer keys, labels made into file names, the protocol table's thresholds and goals, the
// renderings (summary.md, aggregate.csv, JSON), and errors naming the file at fault. Every run directory is written by hand in a
// temporary directory, with statistics worked out by hand in the comments.
#include "rl/sweep.hpp"

#include <array>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <fstream>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "rl/training_run.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using test_util::Contains;
using test_util::MessageContains;
using test_util::TempDir;
using Row = std::array<double, 5>;  // real_steps, model_steps, return_mean, return_std, wall
using SweepPointRow = std::array<double, 2>;  // real_steps, return_mean

void WriteCurve(const fs::path& dir, const std::vector<Row>& rows) {
  std::ofstream curve(dir / "learning_curve.csv");
  curve << "real_steps,model_steps,return_mean,return_std,wall_seconds\n";
  for (const Row& r : rows) curve << r[0] << ',' << r[1] << ',' << r[2] << ',' << r[3] << ',' << r[4] << '\n';
}

// A run directory: summary.json with the keys the aggregation reads, and learning_curve.csv.
// `gate` (with `gate_steps`) as summary.json records it since the gate's real steps are counted;
// none: the keys are absent, as in the summaries of older binaries.
fs::path WriteRun(const fs::path& root, const std::string& env, const std::string& agent, int seed,
                  const std::string& status, double wall, const std::vector<Row>& rows,
                  std::optional<double> threshold = std::nullopt,
                  std::optional<std::string> gate = std::nullopt, double gate_steps = 0) {
  const fs::path dir = root / env / agent / ("seed" + std::to_string(seed));
  fs::create_directories(dir);
  nlohmann::json summary = {{"env", env},       {"agent", agent},      {"seed", seed},
                            {"status", status}, {"wall_seconds", wall}, {"threshold", nullptr}};
  if (threshold) summary["threshold"] = *threshold;
  if (gate) {
    summary["gate"] = *gate;
    summary["gate_real_steps"] = gate_steps;
  }
  std::ofstream(dir / "summary.json") << summary.dump(2);
  WriteCurve(dir, rows);
  return dir;
}

// A finished run in root/env/dir_name/seedS whose summary.json has, besides the keys WriteRun
// writes, those of `extra` ("updates", "model_parameters", "hyperparameters", "gate", ...).
fs::path WriteRunWith(const fs::path& root, const std::string& env, const std::string& agent,
                      const std::string& dir_name, int seed, double wall,
                      const std::vector<Row>& rows, const nlohmann::json& extra) {
  const fs::path dir = root / env / dir_name / ("seed" + std::to_string(seed));
  fs::create_directories(dir);
  nlohmann::json summary = {{"env", env},           {"agent", agent},       {"seed", seed},
                            {"status", "finished"}, {"wall_seconds", wall}, {"threshold", nullptr}};
  if (!extra.is_null()) summary.update(extra);  // `{}` reads as null
  std::ofstream(dir / "summary.json") << summary.dump(2);
  WriteCurve(dir, rows);
  return dir;
}

// Evaluations every `interval` real steps, `points` of them, with return -1000 before
// `reach` real steps and `solved` from then on (never when reach is 0); wall seconds = the
// point's number (1, 2, ...).
std::vector<Row> RealStepCurve(double interval, int points, double reach, double solved) {
  std::vector<Row> rows;
  for (int i = 1; i <= points; ++i) {
    const double real = interval * i;
    rows.push_back({real, 0, (reach > 0 && real >= reach) ? solved : -1000.0, 1, double(i)});
  }
  return rows;
}

// Pendulum-v1 (the protocol's threshold -200: no run records one).
//  sac, 5 finished runs, evaluations every 1000 real steps (wall seconds = real steps / 100),
//  return -1000 until the run reaches the threshold and -150 from then on:
//    seed 0 reaches at 1000, seed 1 at 3000, seed 2 never, seed 3 at 2000 (its curve stops at
//    4000), seed 4 at 6000; wall seconds per run 10, 20, 30, 40, 50.
//    Real steps to threshold, by seed: 1000, 3000, 2000, 6000 (4/5 reached); sorted 1000, 2000,
//    3000, 6000: median 2500, q1 (position 0.75) 1750, q3 (position 2.25) 3750, mean 3000,
//    population std sqrt((2000² + 0 + 1000² + 3000²) / 4) = sqrt(3.5e6) = 1870.83.
//    Final returns -150, -150, -1000, -150, -150: mean -320, std 340.
//    Wall seconds to threshold 10, 30, 20, 60: mean 30, std sqrt(350) = 18.71.
//    Curve: 4 points (seed 3's length); point 0: returns -150 and 4 × -1000: mean -830, std 340.
//  dyna-sindy, 20 real steps, evaluations every 1000 model steps (wall = model / 1000 + 1), the
//    free-run gate (no real steps; recorded by the finished runs):
//    seed 0 reaches at 1000 model steps, seed 1 at 3000, seed 2 never; seed 3 "stopped" (not
//    finished: listed apart, not averaged). Model steps to threshold 1000, 3000: median 2000,
//    q1 1500, q3 2500. Wall seconds per run 5, 6, 7; final returns -150, -150, -1000.
//  Speedup 3000 / 20 = 150, over the seeds that reached the threshold only.
// MountainCarContinuous-v0 (threshold 90): sac never reaches it in runs of 3000 and 4000 real
//  steps, dyna-sindy at 50: the speedup is > 3000 / 50 = 60. Its summary records no gate (an
//  older binary's).
// Toy-v0 (no protocol): sac records threshold 5 and reaches it at 100 real steps; dyna-sindy
//  records none and so never reaches any.
struct Synthetic {
  TempDir temp{"sindy_rl_sweep"};
  fs::path root = temp / "sweep";
  fs::path stopped_dir;

  Synthetic() {
    const std::string p = "Pendulum-v1";
    const auto sac = [&](int seed, double wall, int reach, int points) {
      std::vector<Row> rows;
      for (int i = 1; i <= points; ++i) {
        rows.push_back({1000.0 * i, 0, (reach > 0 && i >= reach) ? -150.0 : -1000.0, 1, 10.0 * i});
      }
      WriteRun(root, p, "sac", seed, "finished", wall, rows);
    };
    sac(0, 10, 1, 6);
    sac(1, 20, 3, 6);
    sac(2, 30, 0, 6);
    sac(3, 40, 2, 4);
    // seed 4 as sindy train writes it (rl::RunSummaryJson, with all of its keys).
    sac(4, 50, 6, 6);
    rl::RunSummary summary;
    summary.env = p;
    summary.agent = "sac";
    summary.seed = 4;
    summary.wall_seconds = 50;
    summary.real_steps = 6000;
    summary.status = rl::TrainStatus::kFinished;
    std::ofstream(root / p / "sac" / "seed4" / "summary.json") << rl::RunSummaryJson(summary);
    const auto dyna = [&](int seed, const std::string& status, double wall, int reach, int points) {
      std::vector<Row> rows;
      for (int i = 0; i < points; ++i) {
        rows.push_back({20, 1000.0 * i, (reach > 0 && i >= reach) ? -150.0 : -1000.0, 1, i + 1.0});
      }
      return WriteRun(root, p, "dyna-sindy", seed, status, wall, rows, std::nullopt,
                      status == "finished" ? std::optional<std::string>("free-run")
                                           : std::nullopt);
    };
    dyna(0, "finished", 5, 1, 4);
    dyna(1, "finished", 6, 3, 4);
    dyna(2, "finished", 7, 0, 4);
    stopped_dir = dyna(3, "stopped", 1, 1, 2);
    const std::string m = "MountainCarContinuous-v0";
    WriteRun(root, m, "sac", 0, "finished", 10, {{0, 0, -30, 1, 0}, {3000, 0, 0, 1, 1}});
    WriteRun(root, m, "sac", 1, "finished", 10, {{0, 0, -30, 1, 0}, {4000, 0, -1, 1, 1}});
    WriteRun(root, m, "dyna-sindy", 0, "finished", 5, {{50, 0, -1, 1, 0}, {50, 1000, 93, 1, 1}});
    WriteRun(root, "Toy-v0", "sac", 0, "finished", 1, {{0, 0, 1, 0, 0}, {100, 0, 6, 0, 1}}, 5.0);
    WriteRun(root, "Toy-v0", "dyna-sindy", 0, "finished", 1, {{0, 0, 1, 0, 0}, {100, 0, 6, 0, 1}});
  }
};

bool Nan(double x) { return std::isnan(x); }

}  // namespace

BOOST_AUTO_TEST_SUITE(sweep)

// Linear interpolation between order statistics (NumPy's default), population std; the values
// keep their order.
BOOST_AUTO_TEST_CASE(summarize_computes_medians_and_quartiles) {
  const rl::SweepStats even = rl::Summarize({7, 1, 3, 5});  // sorted 1 3 5 7
  BOOST_TEST(even.count == 4u);
  BOOST_TEST(even.mean == 4.0);
  BOOST_TEST(even.std == std::sqrt(5.0));  // (9 + 1 + 1 + 9) / 4
  BOOST_TEST(even.median == 4.0);          // position 1.5
  BOOST_TEST(even.q1 == 2.5);              // position 0.75: 1 + 0.75 · 2
  BOOST_TEST(even.q3 == 5.5);              // position 2.25: 5 + 0.25 · 2
  BOOST_TEST(even.min == 1.0);
  BOOST_TEST(even.max == 7.0);
  BOOST_TEST(even.values == (std::vector<double>{7, 1, 3, 5}));
  const rl::SweepStats odd = rl::Summarize({50, 10, 40, 20, 30});
  BOOST_TEST(odd.median == 30.0);
  BOOST_TEST(odd.q1 == 20.0);
  BOOST_TEST(odd.q3 == 40.0);
  const rl::SweepStats one = rl::Summarize({5});
  BOOST_TEST(one.median == 5.0);
  BOOST_TEST(one.q1 == 5.0);
  BOOST_TEST(one.q3 == 5.0);
  BOOST_TEST(one.std == 0.0);
  const rl::SweepStats none = rl::Summarize({});
  BOOST_TEST(none.count == 0u);
  BOOST_TEST((Nan(none.mean) && Nan(none.std) && Nan(none.median) && Nan(none.q1) &&
              Nan(none.q3) && Nan(none.min) && Nan(none.max)));
  BOOST_TEST(rl::Quantile({4, 1, 2, 3}, 0.0) == 1.0);
  BOOST_TEST(rl::Quantile({4, 1, 2, 3}, 1.0) == 4.0);
  BOOST_TEST(rl::Quantile({4, 1, 2, 3}, 0.9) == 3.7);  // position 2.7
  BOOST_TEST(Nan(rl::Quantile({}, 0.5)));
  BOOST_CHECK_EXCEPTION(rl::Quantile({1}, 1.5), std::invalid_argument, MessageContains("1.5"));
}

// The statistics per env and agent of the synthetic sweep (see Synthetic).
BOOST_AUTO_TEST_CASE(aggregate_of_run_directories_matches_hand_computed_statistics) {
  const Synthetic s;
  const rl::SweepAggregate a = rl::AggregateSweep(s.root);
  BOOST_TEST_REQUIRE(a.envs.size() == 3u);
  const rl::SweepEnv& pendulum = a.envs.at("Pendulum-v1");
  BOOST_TEST(*pendulum.threshold == -200.0);
  BOOST_TEST(pendulum.goal == "20 real steps, no fine-tuning");
  BOOST_TEST(pendulum.paper_speedup == "60×");

  const rl::SweepGroup& sac = pendulum.agents.at("sac");
  BOOST_TEST(sac.runs.size() == 5u);
  BOOST_TEST(sac.not_finished.empty());
  BOOST_TEST(sac.reached() == 4u);
  BOOST_TEST(sac.not_reached() == 1u);
  const rl::SweepStats& real = sac.real_steps_to_threshold;
  BOOST_TEST(real.values == (std::vector<double>{1000, 3000, 2000, 6000}));  // by seed
  BOOST_TEST(real.median == 2500.0);
  BOOST_TEST(real.q1 == 1750.0);
  BOOST_TEST(real.q3 == 3750.0);
  BOOST_TEST(real.mean == 3000.0);
  BOOST_TEST(real.std == std::sqrt(3.5e6), boost::test_tools::tolerance(1e-12));
  BOOST_TEST(real.min == 1000.0);
  BOOST_TEST(real.max == 6000.0);
  BOOST_TEST(sac.model_steps_to_threshold.mean == 0.0);
  BOOST_TEST(sac.wall_seconds_to_threshold.mean == 30.0);
  BOOST_TEST(sac.wall_seconds.median == 30.0);
  BOOST_TEST(sac.wall_seconds.q1 == 20.0);
  BOOST_TEST(sac.wall_seconds.q3 == 40.0);
  BOOST_TEST(sac.final_return.mean == -320.0);
  BOOST_TEST(sac.final_return.std == 340.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(sac.shortest_budget == 4000.0);
  BOOST_TEST_REQUIRE(sac.results.size() == 5u);
  BOOST_TEST(!sac.results[2].threshold_point);  // seed 2 never reached it
  BOOST_TEST(*sac.results[1].threshold_point == 2u);
  BOOST_TEST(*sac.results[1].threshold == -200.0);
  BOOST_TEST_REQUIRE(sac.curve.size() == 4u);
  BOOST_TEST(sac.curve[0].real_steps == 1000.0);
  BOOST_TEST(sac.curve[0].return_mean == -830.0);
  BOOST_TEST(sac.curve[0].return_std == 340.0, boost::test_tools::tolerance(1e-12));

  const rl::SweepGroup& dyna = pendulum.agents.at("dyna-sindy");
  BOOST_TEST(dyna.runs.size() == 3u);
  BOOST_TEST(dyna.reached() == 2u);
  BOOST_TEST(dyna.not_reached() == 1u);
  BOOST_TEST_REQUIRE(dyna.not_finished.size() == 1u);
  BOOST_TEST(dyna.not_finished[0].status == "stopped");
  BOOST_TEST(dyna.not_finished[0].seed == 3u);
  BOOST_TEST(dyna.real_steps_to_threshold.median == 20.0);
  BOOST_TEST(dyna.model_steps_to_threshold.median == 2000.0);
  BOOST_TEST(dyna.model_steps_to_threshold.q1 == 1500.0);
  BOOST_TEST(dyna.model_steps_to_threshold.q3 == 2500.0);
  BOOST_TEST(dyna.model_steps_to_threshold.std == 1000.0);
  BOOST_TEST(dyna.wall_seconds.mean == 6.0);

  BOOST_TEST((pendulum.speedup.kind == rl::SweepSpeedup::Kind::kRatio));
  BOOST_TEST(pendulum.speedup.value == 150.0);
  BOOST_TEST(pendulum.speedup.partial);

  const rl::SweepEnv& car = a.envs.at("MountainCarContinuous-v0");
  BOOST_TEST(*car.threshold == 90.0);
  BOOST_TEST((car.speedup.kind == rl::SweepSpeedup::Kind::kLowerBound));
  BOOST_TEST(car.speedup.value == 60.0);
  BOOST_TEST(car.speedup.baseline_budget == 3000.0);
  BOOST_TEST(car.speedup.baseline_runs == 2u);
  BOOST_TEST(!car.speedup.partial);
  BOOST_TEST(car.agents.at("sac").reached() == 0u);

  const rl::SweepEnv& toy = a.envs.at("Toy-v0");
  BOOST_TEST(*toy.threshold == 5.0);  // the run's own
  BOOST_TEST(toy.goal.empty());
  BOOST_TEST(toy.paper_speedup == "-");
  BOOST_TEST(toy.agents.at("sac").reached() == 1u);
  BOOST_TEST(!toy.agents.at("dyna-sindy").results[0].threshold);  // no protocol, none recorded
  BOOST_TEST(toy.agents.at("dyna-sindy").reached() == 0u);
  BOOST_TEST((toy.speedup.kind == rl::SweepSpeedup::Kind::kUndefined));
}

// Runs built in memory aggregate the same way (no files needed), in any order.
BOOST_AUTO_TEST_CASE(aggregate_runs_in_memory) {
  std::vector<rl::SweepRun> runs;
  for (const std::uint64_t seed : {2u, 0u, 1u}) {
    rl::SweepRun run;
    run.env = "CartPole-v1";
    run.agent = "sac";
    run.seed = seed;
    run.wall_seconds = 1.0;
    run.curve = {{100, 0, 10, 0, 1}, {200.0 * (seed + 1), 0, 480, 0, 2}};
    runs.push_back(run);
  }
  runs[0].status = "model_rejected";  // seed 2
  const rl::SweepAggregate a = rl::AggregateRuns(runs);
  const rl::SweepGroup& g = a.envs.at("CartPole-v1").agents.at("sac");
  BOOST_TEST(g.runs.size() == 2u);
  BOOST_TEST(g.runs[0].seed == 0u);  // by seed
  BOOST_TEST(g.not_finished.size() == 1u);
  BOOST_TEST(g.real_steps_to_threshold.values == (std::vector<double>{200, 400}));  // 475
  BOOST_TEST(g.real_steps_to_threshold.median == 300.0);
}

// summary.md, aggregate.csv and the plots as `sindy sweep --aggregate` writes them, and the JSON.
BOOST_AUTO_TEST_CASE(renderings_show_the_statistics) {
  const Synthetic s;
  const rl::SweepAggregate a = rl::AggregateSweep(s.root);
  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(Contains(md, "## Pendulum-v1 (threshold -200)\n"));
  // Every run that reaches the threshold stays above it (return -150 from then on): its real
  // steps to stay solved are those to threshold. Updates per run: only seed 4's summary (written
  // by rl::RunSummaryJson) has the key, with 0; dyna-sindy's have none.
  BOOST_TEST(Contains(md,
                      "| sac | 5 | 4/5 | - | 3,000 ± 1,871 | 0 ± 0 | 30 ± 18.71 | "
                      "3,000 ± 1,871 (4/5) | 30 ± 14.14 | 0 ± 0 (1/5) | -320 ± 340 |\n"));
  BOOST_TEST(Contains(md,
                      "| dyna-sindy | 3 (+1 not finished) | 2/3 | free-run gate, no real "
                      "steps | 20 ± 0 | 2,000 ± 1,000 | 3 ± 1 | 20 ± 0 (2/3) | 6 ± 0.8165 | "
                      "- | -433.3 ± 400.7 |\n"));
  BOOST_TEST(Contains(md, "dyna-sindy seed 3: status stopped (" + s.stopped_dir.string() + ")"));
  BOOST_TEST(Contains(md, "(sac / dyna-sindy): 150× (over the seeds that reached the threshold "
                          "only); dyna-sindy's real steps include its gate's (free-run gate, no "
                          "real steps); the paper's: 60×\n"));
  // No mbpo runs: its three cells are "-"; wall seconds per run 6 and 30.
  BOOST_TEST(Contains(md,
                      "| Pendulum-v1 (20 real steps, no fine-tuning) | 20 ± 0 (2/3; free-run "
                      "gate, no real steps) | 3,000 ± 1,871 (4/5) | 150× | 60× | - | - | - | - | "
                      "20 ± 0 (2/3) / 3,000 ± 1,871 (4/5) (150×) | 3 / 30 | -433.3 ± 400.7 / "
                      "-320 ± 340 | - | 6 s / 30 s, 0 updates (1/5) / - |\n"));
  BOOST_TEST(Contains(md, "Speedup in real steps to stay solved (sac / dyna-sindy): 150× (over the "
                          "seeds that stayed solved only)\n"));
  BOOST_TEST(Contains(md, "(sac / dyna-sindy): > 60× (sac reached the threshold in none of its 2 "
                          "runs of at least 3,000 real steps); 1 dyna-sindy run(s) recorded no "
                          "gate (older binaries): a gate's real steps are not in their counts; "
                          "the paper's: 500×"));
  BOOST_TEST(Contains(md, "| 50 ± 0 (1/1; gate not recorded) |"));
  BOOST_TEST(Contains(md, "| Toy-v0 | not reached (0/1 in 100 real steps; gate not recorded) | "
                          "100 ± 0 (1/1) | - | - |"));
  BOOST_TEST(md.find("## Dyna-SINDy against SAC") < md.find("## MountainCarContinuous-v0"));
  BOOST_TEST(!Contains(rl::SweepSummaryMarkdown(a), "![Pendulum-v1]"));
  BOOST_TEST(Contains(rl::SweepSummaryMarkdown(a, {"Pendulum-v1"}),
                      "\n![Pendulum-v1](Pendulum-v1.png)\n"));

  const std::string csv = rl::SweepCurveCsv(a);
  BOOST_TEST(Contains(csv, "env,agent,point,seeds,real_steps,model_steps,return_mean,return_std,"
                           "wall_seconds\n"));
  BOOST_TEST(Contains(csv, "\nPendulum-v1,sac,0,5,1000,0,-830,340,10\n"));
  BOOST_TEST(Contains(rl::SweepCurveData(a.envs.at("Pendulum-v1").agents.at("dyna-sindy")),
                      "20 1020 -716.66666666666663 "));  // point 1: real, real + model, mean
  const std::string gp = rl::SweepPlotScript(a.envs.at("Pendulum-v1"));
  BOOST_TEST(Contains(gp, "'curve-Pendulum-v1-sac.dat' using 1:3:4 with yerrorlines title 'sac "
                          "(5 seeds)', -200 title 'threshold' dt 2\n"));

  const nlohmann::json j = nlohmann::json::parse(rl::SweepAggregateJson(a));
  const nlohmann::json& sac = j["envs"]["Pendulum-v1"]["agents"]["sac"];
  BOOST_TEST(sac["runs"] == 5);
  BOOST_TEST(sac["reached"] == 4);
  BOOST_TEST(sac["not_reached"] == 1);
  BOOST_TEST(sac["real_steps_to_threshold"]["median"] == 2500.0);
  BOOST_TEST(sac["real_steps_to_threshold"]["q1"] == 1750.0);
  BOOST_TEST(sac["real_steps_to_threshold"]["q3"] == 3750.0);
  BOOST_TEST(sac["per_run"][2]["real_steps_to_threshold"].is_null());
  BOOST_TEST(j["envs"]["Pendulum-v1"]["speedup"]["kind"] == "ratio");
  BOOST_TEST(j["envs"]["Pendulum-v1"]["speedup"]["value"] == 150.0);
  BOOST_TEST(j["envs"]["MountainCarContinuous-v0"]["speedup"]["kind"] == "lower_bound");
  BOOST_TEST(j["envs"]["Toy-v0"]["speedup"]["value"].is_null());
  const nlohmann::json& dyna = j["envs"]["Pendulum-v1"]["agents"]["dyna-sindy"];
  BOOST_TEST(dyna["not_finished"][0]["status"] == "stopped");
  BOOST_TEST(j["envs"]["Toy-v0"]["agents"]["dyna-sindy"]["real_steps_to_threshold"]["median"]
                 .is_null());

  // The files: the returned text is summary.md's.
  const std::string written = rl::WriteSweepAggregate(a, s.root);
  BOOST_TEST(test_util::ReadText(s.root / "summary.md") == written);
  BOOST_TEST(test_util::ReadText(s.root / "aggregate.csv") == csv);
  BOOST_TEST(fs::exists(s.root / "Pendulum-v1.gp"));
  BOOST_TEST(fs::exists(s.root / "curve-MountainCarContinuous-v0-dyna-sindy.dat"));
}

// Real steps count every step on the real system, the gate's included: a dyna-sindy run whose
// validation gate took 1200 real steps on top of its 20 steps of SINDy data reaches the threshold
// at 1220 real steps (its curve), and the speedup divides by that. The tables name the gate and
// its steps; summary.json's keys reach the per-run results and the JSON.
BOOST_AUTO_TEST_CASE(the_gates_real_steps_count_in_the_ratio_and_the_tables_name_it) {
  TempDir temp("sindy_rl_sweep");
  const fs::path root = temp / "sweep";
  const std::string p = "Pendulum-v1";
  const double gate_steps = 1200, sindy_steps = 20, first = sindy_steps + gate_steps;
  for (int seed : {0, 1}) {
    WriteRun(root, p, "dyna-sindy", seed, "finished", 5,
             {{first, 0, -1000, 1, 1}, {first, 1000, -150, 1, 2}}, std::nullopt,
             std::string("validation"), gate_steps);
  }
  WriteRun(root, p, "sac", 0, "finished", 10, {{1000, 0, -1000, 1, 1}, {3000, 0, -150, 1, 2}});
  const rl::SweepAggregate a = rl::AggregateSweep(root);
  const rl::SweepEnv& env = a.envs.at(p);
  const rl::SweepGroup& dyna = env.agents.at("dyna-sindy");
  BOOST_TEST(dyna.gates == std::vector<std::string>{"validation"});
  BOOST_TEST(dyna.gate_not_recorded == 0u);
  BOOST_TEST(dyna.gate_real_steps.mean == gate_steps);
  BOOST_TEST(*dyna.results[0].gate == "validation");
  BOOST_TEST(*dyna.results[0].gate_real_steps == gate_steps);
  BOOST_TEST(dyna.real_steps_to_threshold.mean == first);
  BOOST_TEST(dyna.real_steps_to_threshold.mean >= gate_steps);
  BOOST_TEST(env.agents.at("sac").gates.empty());
  BOOST_TEST((env.speedup.kind == rl::SweepSpeedup::Kind::kRatio));
  BOOST_TEST(env.speedup.value == 3000.0 / first);
  BOOST_TEST(rl::SweepGateText(dyna) == "validation gate, 1,200 ± 0 real steps");
  BOOST_TEST(rl::SweepGateText(env.agents.at("sac")).empty());
  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(Contains(md, "dyna-sindy: real steps to threshold (the gate's included; which gate)"));
  BOOST_TEST(Contains(md, "| 1,220 ± 0 (2/2; validation gate, 1,200 ± 0 real steps) | 3,000 ± 0 "
                          "(1/1) | 2.459× |"));
  BOOST_TEST(Contains(md, "| dyna-sindy | 2 | 2/2 | validation gate, 1,200 ± 0 real steps | "
                          "1,220 ± 0 |"));
  BOOST_TEST(Contains(md, "dyna-sindy's real steps include its gate's (validation gate, "
                          "1,200 ± 0 real steps)"));
  const nlohmann::json j = nlohmann::json::parse(rl::SweepAggregateJson(a));
  const nlohmann::json& group = j["envs"][p]["agents"]["dyna-sindy"];
  BOOST_TEST(group["gates"][0] == "validation");
  BOOST_TEST(group["gate_real_steps"]["mean"] == gate_steps);
  BOOST_TEST(group["per_run"][1]["gate"] == "validation");
  BOOST_TEST(group["per_run"][1]["gate_real_steps"] == gate_steps);
  BOOST_TEST(j["envs"][p]["agents"]["sac"]["per_run"][0]["gate"].is_null());
}

// Next to the first crossing, the real steps from which a run stays solved (rl/metrics.hpp): a
// sac run that crosses CartPole's 475 at 2000 real steps and falls back stays solved only from
// 4000; one that ends below it never stays solved; dyna-sindy stays from its first evaluation. The
// stays-solved speedup divides the means of the runs that stayed: sac's 4000 (1 of 2) / 30.
BOOST_AUTO_TEST_CASE(stays_solved_is_reported_next_to_the_first_crossing) {
  std::vector<rl::SweepRun> runs;
  const auto run = [&](const std::string& agent, std::uint64_t seed, std::vector<SweepPointRow> rows) {
    rl::SweepRun r;
    r.env = "CartPole-v1";
    r.agent = agent;
    r.seed = seed;
    for (const SweepPointRow& row : rows) r.curve.push_back({row[0], 0, row[1], 0, 1});
    runs.push_back(r);
  };
  run("sac", 0, {{1000, 10}, {2000, 480}, {3000, 300}, {4000, 500}, {5000, 490}});
  run("sac", 1, {{1000, 10}, {2000, 480}, {3000, 300}});
  run("dyna-sindy", 0, {{30, 500}, {30, 500}});
  const rl::SweepAggregate a = rl::AggregateRuns(runs);
  const rl::SweepEnv& env = a.envs.at("CartPole-v1");
  const rl::SweepGroup& sac = env.agents.at("sac");
  BOOST_TEST(sac.reached() == 2u);
  BOOST_TEST(sac.real_steps_to_threshold.values == (std::vector<double>{2000, 2000}));
  BOOST_TEST(sac.stayed_solved() == 1u);
  BOOST_TEST(sac.real_steps_to_stay_solved.values == (std::vector<double>{4000}));
  BOOST_TEST(*sac.results[0].stay_solved_point == 3u);
  BOOST_TEST(!sac.results[1].stay_solved_point);
  BOOST_TEST(!sac.results[1].real_steps_to_stay_solved);
  BOOST_TEST(*env.agents.at("dyna-sindy").results[0].real_steps_to_stay_solved == 30.0);
  BOOST_TEST(env.speedup.value == 2000.0 / 30.0);
  BOOST_TEST((env.stay_solved_speedup.kind == rl::SweepSpeedup::Kind::kRatio));
  BOOST_TEST(env.stay_solved_speedup.value == 4000.0 / 30.0);
  BOOST_TEST(env.stay_solved_speedup.partial);
  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(Contains(md, "| 30 ± 0 (1/1) / 4,000 ± 0 (1/2) (133.3×) |"), md);
  BOOST_TEST(Contains(md, "Speedup in real steps to stay solved (sac / dyna-sindy): 133.3× (over "
                          "the seeds that stayed solved only)"), md);
  const nlohmann::json j = nlohmann::json::parse(rl::SweepAggregateJson(a));
  BOOST_TEST(j["envs"]["CartPole-v1"]["agents"]["sac"]["stayed_solved"] == 1);
  BOOST_TEST(j["envs"]["CartPole-v1"]["agents"]["sac"]["real_steps_to_stay_solved"]["mean"] ==
             4000.0);
  BOOST_TEST(j["envs"]["CartPole-v1"]["agents"]["sac"]["per_run"][1]["real_steps_to_stay_solved"]
                 .is_null());
  BOOST_TEST(j["envs"]["CartPole-v1"]["stay_solved_speedup"]["kind"] == "ratio");

  // sac stays solved in none of its runs: the stays-solved speedup is bounded below by its
  // shortest budget (3000 real steps) over dyna-sindy's 30.
  runs.erase(runs.begin());
  const rl::SweepAggregate bounded = rl::AggregateRuns(runs);
  const rl::SweepSpeedup& stay = bounded.envs.at("CartPole-v1").stay_solved_speedup;
  BOOST_TEST((stay.kind == rl::SweepSpeedup::Kind::kLowerBound));
  BOOST_TEST(stay.value == 3000.0 / 30.0);
  BOOST_TEST(Contains(rl::SweepSummaryMarkdown(bounded),
                      "(sac / dyna-sindy): > 100× (sac stayed solved in none of its 1 runs of at "
                      "least 3,000 real steps)"));
}

// Every failure names the file at fault; an unreadable run stops the whole aggregation.
BOOST_AUTO_TEST_CASE(bad_run_directories_give_errors_naming_the_file) {
  TempDir temp("sindy_rl_sweep");
  const fs::path root = temp / "sweep";
  const fs::path good = WriteRun(root, "Pendulum-v1", "sac", 0, "finished", 1, {{0, 0, 1, 1, 1}});
  BOOST_TEST(rl::ReadSweepRun(good).curve.size() == 1u);

  const fs::path no_curve = WriteRun(root, "Pendulum-v1", "sac", 1, "finished", 1, {{0, 0, 1, 1, 1}});
  fs::remove(no_curve / "learning_curve.csv");
  BOOST_CHECK_EXCEPTION(rl::ReadSweepRun(no_curve), std::runtime_error,
                        MessageContains((no_curve / "learning_curve.csv").string() + ": missing"));
  // ... and through the whole directory.
  BOOST_CHECK_EXCEPTION(rl::AggregateSweep(root), std::runtime_error,
                        MessageContains((no_curve / "learning_curve.csv").string() + ": missing"));
  fs::remove_all(no_curve);

  const fs::path empty = temp / "not-a-run";
  fs::create_directories(empty);
  BOOST_CHECK_EXCEPTION(rl::ReadSweepRun(empty), std::runtime_error,
                        MessageContains((empty / "summary.json").string() + ": missing"));

  const fs::path no_key = WriteRun(temp / "b", "Pendulum-v1", "sac", 0, "finished", 1, {{0, 0, 1, 1, 1}});
  std::ofstream(no_key / "summary.json") << R"({"env": "Pendulum-v1", "agent": "sac", "seed": 0})";
  BOOST_CHECK_EXCEPTION(rl::ReadSweepRun(no_key), std::runtime_error,
                        MessageContains((no_key / "summary.json").string() +
                                        ": [json.exception.out_of_range.403] key 'wall_seconds' "
                                        "not found"));
  std::ofstream(no_key / "summary.json") << "{ not json";
  BOOST_CHECK_EXCEPTION(rl::ReadSweepRun(no_key), std::runtime_error,
                        MessageContains((no_key / "summary.json").string() + ": [json.exception"));

  const fs::path bad_column = WriteRun(temp / "c", "Pendulum-v1", "sac", 0, "finished", 1, {});
  std::ofstream(bad_column / "learning_curve.csv")
      << "real_steps,model_steps,return,return_std,wall_seconds\n0,0,1,1,1\n";
  BOOST_CHECK_EXCEPTION(rl::ReadSweepRun(bad_column), std::runtime_error,
                        MessageContains((bad_column / "learning_curve.csv").string() +
                                        ":1: no column 'return_mean'"));
  std::ofstream(bad_column / "learning_curve.csv")
      << "real_steps,model_steps,return_mean,return_std,wall_seconds\n";
  BOOST_CHECK_EXCEPTION(rl::ReadSweepRun(bad_column), std::runtime_error,
                        MessageContains((bad_column / "learning_curve.csv").string() +
                                        ":2:1: no data rows after the header"));

  // A stopped run is no error: it is counted apart.
  WriteRun(root, "Pendulum-v1", "sac", 5, "stopped", 1, {{0, 0, 1, 1, 1}});
  const rl::SweepAggregate a = rl::AggregateSweep(root);
  BOOST_TEST(a.envs.at("Pendulum-v1").agents.at("sac").runs.size() == 1u);
  BOOST_TEST(a.envs.at("Pendulum-v1").agents.at("sac").not_finished.size() == 1u);

  fs::create_directories(temp / "nothing");
  BOOST_CHECK_EXCEPTION(rl::AggregateSweep(temp / "nothing"), std::invalid_argument,
                        MessageContains((temp / "nothing").string() + ": no summary.json below it"));
  BOOST_CHECK_EXCEPTION(rl::AggregateSweep(temp / "nowhere"), std::invalid_argument,
                        MessageContains((temp / "nowhere").string() + ": not a directory"));
}

// dyna-sindy against mbpo, next to the paper's speedup over MBPO (the protocol table).
// Pendulum-v1 (threshold -200, the paper's 40×):
//  mbpo, 3 runs, evaluations every 250 real steps (6 of them, wall seconds = point number),
//    reaching -150 at 500, 1500 and 1000 real steps (seeds 0, 1, 2) and staying there: real
//    steps to threshold mean 1000, population std sqrt((500² + 500² + 0) / 3) = 408.2; wall
//    seconds to threshold 2, 6, 4: 4 ± 1.633; wall seconds per run 100, 200, 300: 200 ± 81.65;
//    updates 10000, 30000, 20000: 20,000 ± 8,165; an ensemble of 862,464 parameters;
//  dyna-sindy, 2 runs of 20 real steps (free-run gate), at -150 from 1000 model steps on;
//    updates 1000 and 3000 (2,000 ± 1,000), model parameters 0 (no network model).
//  Speedup over mbpo: 1000 / 20 = 50, first crossing and stays solved alike.
// MountainCarContinuous-v0 (threshold 90, the paper's 200×): mbpo never reaches it in runs of
//  2000 and 3000 real steps, dyna-sindy seed 0 at 50 real steps and seed 1 never: a lower bound
//  2000 / 50 = 40, over dyna-sindy's seeds that reached it only.
// InvertedPendulum-v4 (threshold 950, the paper's 4–100×): mbpo reaches it at 500, dyna-sindy
//  never: undefined.
BOOST_AUTO_TEST_CASE(mbpo_rows_and_the_speedup_over_mbpo) {
  TempDir temp("sindy_rl_sweep");
  const fs::path root = temp / "sweep";
  const std::string p = "Pendulum-v1";
  const double mbpo_reach[3] = {500, 1500, 1000}, mbpo_updates[3] = {10000, 30000, 20000};
  for (int seed = 0; seed < 3; ++seed) {
    WriteRunWith(root, p, "mbpo", "mbpo", seed, 100.0 * (seed + 1),
                 RealStepCurve(250, 6, mbpo_reach[seed], -150),
                 {{"gate", nullptr},
                  {"gate_real_steps", 0},
                  {"updates", mbpo_updates[seed]},
                  {"model_parameters", 862464},
                  {"model_trainings", 4},
                  {"model_holdout_mse", 0.01}});
  }
  for (int seed = 0; seed < 2; ++seed) {
    WriteRunWith(root, p, "dyna-sindy", "dyna-sindy", seed, 5,
                 {{20, 0, -1000, 1, 1}, {20, 1000, -150, 1, 2}},
                 {{"gate", "free-run"},
                  {"gate_real_steps", 0},
                  {"updates", 1000 + 2000 * seed},
                  {"model_parameters", 0}});
  }
  const std::string m = "MountainCarContinuous-v0";
  WriteRunWith(root, m, "mbpo", "mbpo", 0, 10, RealStepCurve(1000, 2, 0, 0), {{"gate", nullptr}});
  WriteRunWith(root, m, "mbpo", "mbpo", 1, 10, RealStepCurve(1000, 3, 0, 0), {{"gate", nullptr}});
  WriteRunWith(root, m, "dyna-sindy", "dyna-sindy", 0, 5, {{50, 0, -1, 1, 0}, {50, 1000, 93, 1, 1}},
               {{"gate", "free-run"}, {"gate_real_steps", 0}});
  WriteRunWith(root, m, "dyna-sindy", "dyna-sindy", 1, 5, {{50, 0, -1, 1, 0}, {50, 1000, 3, 1, 1}},
               {{"gate", "free-run"}, {"gate_real_steps", 0}});
  const std::string ip = "InvertedPendulum-v4";
  WriteRunWith(root, ip, "mbpo", "mbpo", 0, 10, RealStepCurve(250, 2, 500, 1000), {});
  WriteRunWith(root, ip, "dyna-sindy", "dyna-sindy", 0, 5,
               {{30, 0, 10, 1, 0}, {30, 1000, 20, 1, 1}},
               {{"gate", "free-run"}, {"gate_real_steps", 0}});
  const rl::SweepAggregate a = rl::AggregateSweep(root);

  const rl::SweepEnv& pendulum = a.envs.at(p);
  BOOST_TEST(pendulum.paper_mbpo_speedup == "40×");
  const rl::SweepGroup& mbpo = pendulum.agents.at("mbpo");
  BOOST_TEST(mbpo.agent == "mbpo");
  BOOST_TEST(mbpo.run_agent == "mbpo");
  BOOST_TEST(mbpo.reached() == 3u);
  BOOST_TEST(mbpo.real_steps_to_threshold.values == (std::vector<double>{500, 1500, 1000}));
  BOOST_TEST(mbpo.real_steps_to_threshold.mean == 1000.0);
  BOOST_TEST(mbpo.gates.empty());
  BOOST_TEST(mbpo.gate_not_recorded == 0u);  // mbpo has no gate
  BOOST_TEST(mbpo.updates.values == (std::vector<double>{10000, 30000, 20000}));
  BOOST_TEST(mbpo.model_parameters.count == 3u);
  BOOST_TEST(mbpo.model_parameters.min == 862464.0);
  BOOST_TEST(mbpo.model_parameters.max == 862464.0);
  BOOST_TEST(pendulum.agents.at("dyna-sindy").model_parameters.count == 0u);  // 0: no network
  BOOST_TEST((pendulum.mbpo_speedup.kind == rl::SweepSpeedup::Kind::kRatio));
  BOOST_TEST(pendulum.mbpo_speedup.value == 50.0);
  BOOST_TEST(!pendulum.mbpo_speedup.partial);
  BOOST_TEST(pendulum.mbpo_speedup.baseline == "mbpo");
  BOOST_TEST(pendulum.mbpo_speedup.agent == "dyna-sindy");
  BOOST_TEST(pendulum.mbpo_speedup.baseline_runs == 3u);
  BOOST_TEST(pendulum.mbpo_speedup.baseline_budget == 1500.0);
  BOOST_TEST((pendulum.mbpo_stay_solved_speedup.kind == rl::SweepSpeedup::Kind::kRatio));
  BOOST_TEST(pendulum.mbpo_stay_solved_speedup.value == 50.0);
  // No sac ran: the SAC speedup is undefined, its baseline the default label.
  BOOST_TEST(pendulum.baseline == "sac");
  BOOST_TEST((pendulum.speedup.kind == rl::SweepSpeedup::Kind::kUndefined));
  BOOST_TEST(!pendulum.untuned_speedup);

  const rl::SweepEnv& car = a.envs.at(m);
  BOOST_TEST((car.mbpo_speedup.kind == rl::SweepSpeedup::Kind::kLowerBound));
  BOOST_TEST(car.mbpo_speedup.value == 40.0);
  BOOST_TEST(car.mbpo_speedup.partial);
  BOOST_TEST(car.mbpo_speedup.baseline_budget == 2000.0);
  const rl::SweepEnv& inverted = a.envs.at(ip);
  BOOST_TEST((inverted.mbpo_speedup.kind == rl::SweepSpeedup::Kind::kUndefined));
  BOOST_TEST(std::isnan(inverted.mbpo_speedup.value));

  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(Contains(md, "| mbpo: real steps to threshold | ratio vs mbpo | paper vs mbpo |"));
  BOOST_TEST(Contains(md, "| wall s and updates per run, dyna-sindy / sac / mbpo |\n"));
  BOOST_TEST(Contains(md,
                      "| Pendulum-v1 (20 real steps, no fine-tuning) | 20 ± 0 (2/2; free-run "
                      "gate, no real steps) | - | - | 60× | - | 1,000 ± 408 (3/3) | 50× | 40× | "),
             md);
  BOOST_TEST(Contains(md, "| 5 s, 2,000 updates / - / 200 s, 20,000 updates |\n"));
  BOOST_TEST(Contains(md,
                      "| mbpo | 3 | 3/3 | - | 1,000 ± 408 | 0 ± 0 | 4 ± 1.633 | "
                      "1,000 ± 408 (3/3) | 200 ± 81.65 | 20,000 ± 8,165 | -150 ± 0 |\n"));
  BOOST_TEST(Contains(md,
                      "| dyna-sindy | 2 | 2/2 | free-run gate, no real steps | 20 ± 0 | "
                      "1,000 ± 0 | 2 ± 0 | 20 ± 0 (2/2) | 5 ± 0 | 2,000 ± 1,000 | -150 ± 0 |"));
  BOOST_TEST(Contains(md, "\n\nmbpo: model of 862,464 parameters\n"));
  BOOST_TEST(!Contains(md, "dyna-sindy: model of"));
  BOOST_TEST(Contains(md,
                      "\nSpeedup over mbpo in real steps to threshold (mbpo / dyna-sindy): "
                      "50×; the paper's: 40×\n"));
  BOOST_TEST(Contains(md,
                      "\nSpeedup over mbpo in real steps to stay solved (mbpo / dyna-sindy): "
                      "50×\n"));
  BOOST_TEST(Contains(md,
                      "| MountainCarContinuous-v0 (100 real steps) | 50 ± 0 (1/2; free-run "
                      "gate, no real steps) | - | - | 500× | - | not reached (0/2 in 2,000 real "
                      "steps) | > 40× | 200× | "));
  BOOST_TEST(Contains(md,
                      "(mbpo / dyna-sindy): > 40× (mbpo reached the threshold in none of its 2 "
                      "runs of at least 2,000 real steps; dyna-sindy over the seeds that "
                      "reached it only); the paper's: 200×\n"));
  BOOST_TEST(Contains(md, "| 500 ± 0 (1/1) | - | 4–100× | "));
  BOOST_TEST(Contains(md,
                      "(mbpo / dyna-sindy): - (needs both agents with at least one seed at the "
                      "threshold); the paper's: 4–100×\n"));

  const nlohmann::json j = nlohmann::json::parse(rl::SweepAggregateJson(a));
  const nlohmann::json& pj = j["envs"][p];
  BOOST_TEST(pj["paper_mbpo_speedup"] == "40×");
  BOOST_TEST(pj["mbpo_speedup"]["kind"] == "ratio");
  BOOST_TEST(pj["mbpo_speedup"]["value"] == 50.0);
  BOOST_TEST(pj["mbpo_speedup"]["baseline"] == "mbpo");
  BOOST_TEST(pj["mbpo_speedup"]["baseline_runs"] == 3);
  BOOST_TEST(!pj["mbpo_speedup"].contains("sac_runs"));
  BOOST_TEST(pj["mbpo_stay_solved_speedup"]["value"] == 50.0);
  BOOST_TEST(pj["baseline"] == "sac");
  BOOST_TEST(pj["speedup"]["kind"] == "undefined");
  BOOST_TEST(pj["untuned_speedup"].is_null());
  BOOST_TEST(pj["agents"]["mbpo"]["updates"]["mean"] == 20000.0);
  BOOST_TEST(pj["agents"]["mbpo"]["model_parameters"]["values"][2] == 862464.0);
  BOOST_TEST(pj["agents"]["mbpo"]["per_run"][1]["updates"] == 30000.0);
  BOOST_TEST(pj["agents"]["mbpo"]["per_run"][1]["model_parameters"] == 862464.0);
  BOOST_TEST(pj["agents"]["dyna-sindy"]["model_parameters"]["count"] == 0);
  BOOST_TEST(j["envs"][m]["mbpo_speedup"]["kind"] == "lower_bound");
  BOOST_TEST(j["envs"][m]["mbpo_speedup"]["partial"] == true);
  BOOST_TEST(j["envs"][ip]["mbpo_speedup"]["value"].is_null());

  // An mbpo run without evaluations bounds nothing (runs built in memory: a curve file needs a
  // row).
  std::vector<rl::SweepRun> runs;
  rl::SweepRun dyna;
  dyna.env = p;
  dyna.agent = "dyna-sindy";
  dyna.curve = {{20, 1000, -150, 1, 1}};
  runs.push_back(dyna);
  rl::SweepRun empty = dyna;
  empty.agent = "mbpo";
  empty.curve.clear();
  runs.push_back(empty);
  const rl::SweepAggregate none = rl::AggregateRuns(runs);
  const rl::SweepSpeedup& unbounded = none.envs.at(p).mbpo_speedup;
  BOOST_TEST((unbounded.kind == rl::SweepSpeedup::Kind::kNoBaselineEvaluations));
  BOOST_TEST(Contains(rl::SweepEnvMarkdown(none.envs.at(p)),
                      "(mbpo / dyna-sindy): - (the mbpo runs have no evaluations)"));
  BOOST_TEST(nlohmann::json::parse(rl::SweepAggregateJson(
                 none))["envs"][p]["mbpo_speedup"]["kind"] == "no_mbpo_evaluations");
}

// SAC with rl-baselines3-zoo's tuned settings is a group of its own, "sac (rl-zoo)", and the
// baseline of dyna-sindy's speedup where an env has it; the untuned sac keeps its row and gets a
// speedup line of its own. CartPole-v1 (threshold 475, the paper's 5×): sac reaches it at 20,000
// and 30,000 real steps (25,000 ± 5,000), sac (rl-zoo) at 5,000 and 7,000 (6,000 ± 1,000),
// dyna-sindy at 30: speedup 6000 / 30 = 200, against the untuned sac 25000 / 30 = 833.3.
BOOST_AUTO_TEST_CASE(the_tuned_sac_is_the_baseline_and_the_untuned_one_is_kept) {
  TempDir temp("sindy_rl_sweep");
  const fs::path root = temp / "sweep";
  const std::string c = "CartPole-v1";
  const double sac_reach[2] = {20000, 30000}, zoo_reach[2] = {5000, 7000};
  for (int seed = 0; seed < 2; ++seed) {
    // The untuned runs: one older summary without the key, one saying "default".
    WriteRunWith(
        root, c, "sac", "sac", seed, 100, RealStepCurve(1000, 30, sac_reach[seed], 500),
        seed == 0 ? nlohmann::json::object() : nlohmann::json{{"hyperparameters", "default"}});
    WriteRunWith(root, c, "sac", "sac-rl-zoo", seed, 50,
                 RealStepCurve(1000, 10, zoo_reach[seed], 500),
                 {{"hyperparameters", "rl-zoo"}, {"updates", 10000}});
  }
  WriteRunWith(root, c, "dyna-sindy", "dyna-sindy", 0, 5,
               {{30, 0, 10, 1, 1}, {30, 1000, 500, 1, 2}},
               {{"gate", "free-run"}, {"gate_real_steps", 0}});
  const rl::SweepAggregate a = rl::AggregateSweep(root);
  const rl::SweepEnv& env = a.envs.at(c);
  BOOST_TEST_REQUIRE(env.agents.size() == 3u);  // sac, sac (rl-zoo), dyna-sindy
  const rl::SweepGroup& untuned = env.agents.at("sac");
  const rl::SweepGroup& tuned = env.agents.at("sac (rl-zoo)");
  BOOST_TEST(untuned.runs.size() == 2u);  // absent and "default" are one group
  BOOST_TEST(untuned.hyperparameters == "default");
  BOOST_TEST(tuned.agent == "sac (rl-zoo)");
  BOOST_TEST(tuned.run_agent == "sac");
  BOOST_TEST(tuned.hyperparameters == "rl-zoo");
  BOOST_TEST(tuned.runs[0].hyperparameters == "rl-zoo");
  BOOST_TEST(tuned.gate_not_recorded == 0u);  // a sac: no gate
  BOOST_TEST(tuned.real_steps_to_threshold.mean == 6000.0);
  BOOST_TEST(env.baseline == "sac (rl-zoo)");
  BOOST_TEST((env.speedup.kind == rl::SweepSpeedup::Kind::kRatio));
  BOOST_TEST(env.speedup.value == 200.0);
  BOOST_TEST(env.speedup.baseline == "sac (rl-zoo)");
  BOOST_TEST(env.stay_solved_speedup.value == 200.0);
  BOOST_TEST_REQUIRE(env.untuned_speedup.has_value());
  BOOST_TEST(env.untuned_speedup->baseline == "sac");
  BOOST_TEST(env.untuned_speedup->value == 25000.0 / 30.0);

  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(
      Contains(md, "| sac: real steps to threshold (its preset when tuned) | ratio | paper |"));
  BOOST_TEST(Contains(md,
                      "| CartPole-v1 (30 real steps + 2 episodes) | 30 ± 0 (1/1; free-run gate, "
                      "no real steps) | 6,000 ± 1,000 (2/2; rl-zoo) | 200× | 5× | 25,000 ± 5,000 (2/2) "
                      "(833.3×) | - | - | - | "
                      "30 ± 0 (1/1) / 6,000 ± 1,000 (2/2) (200×) | 2 / 6 | 500 ± 0 / 500 ± 0 "
                      "| - | 5 s / 50 s, 10,000 updates / - |\n"),
             md);
  BOOST_TEST(Contains(md, "| sac | 2 | 2/2 | - | 25,000 ± 5,000 |"));
  BOOST_TEST(Contains(md, "| sac (rl-zoo) | 2 | 2/2 | - | 6,000 ± 1,000 |"));
  BOOST_TEST(Contains(md,
                      "Speedup in real steps to threshold (sac (rl-zoo) / dyna-sindy): 200×; "
                      "dyna-sindy's real steps include its gate's (free-run gate, no real "
                      "steps); the paper's: 5×\n"));
  BOOST_TEST(Contains(md,
                      "\nSpeedup in real steps to threshold against the untuned sac (sac / "
                      "dyna-sindy): 833.3×\n"));
  BOOST_TEST(
      Contains(md, "Speedup in real steps to stay solved (sac (rl-zoo) / dyna-sindy): 200×\n"));
  BOOST_TEST(!Contains(md, "Speedup over mbpo"));  // no mbpo runs, no mbpo lines

  const nlohmann::json j = nlohmann::json::parse(rl::SweepAggregateJson(a));
  const nlohmann::json& e = j["envs"][c];
  BOOST_TEST(e["baseline"] == "sac (rl-zoo)");
  BOOST_TEST(e["speedup"]["value"] == 200.0);
  BOOST_TEST(e["speedup"]["baseline"] == "sac (rl-zoo)");
  BOOST_TEST(e["speedup"]["sac_runs"] == 2);  // the keys of before, for the tuned baseline
  BOOST_TEST(e["speedup"]["sac_budget"] == 10000.0);
  BOOST_TEST(e["untuned_speedup"]["baseline"] == "sac");
  BOOST_TEST(e["untuned_speedup"]["value"] == 25000.0 / 30.0);
  BOOST_TEST(e["agents"]["sac (rl-zoo)"]["agent"] == "sac");
  BOOST_TEST(e["agents"]["sac (rl-zoo)"]["hyperparameters"] == "rl-zoo");
  BOOST_TEST(e["agents"]["sac"]["hyperparameters"] == "default");

  // The files and the plot show the label; the curve file's name is safe.
  const rl::SweepGroup& zoo = env.agents.at("sac (rl-zoo)");
  BOOST_TEST(rl::SweepCurveDataName(zoo) == "curve-CartPole-v1-sac-rl-zoo.dat");
  BOOST_TEST(Contains(rl::SweepPlotScript(env),
                      "'curve-CartPole-v1-sac-rl-zoo.dat' using 1:3:4 with "
                      "yerrorlines title 'sac (rl-zoo) (2 seeds)'"));
  BOOST_TEST(Contains(rl::SweepCurveCsv(a), "\nCartPole-v1,sac (rl-zoo),0,2,1000,0,-1000,0,1\n"));
  rl::WriteSweepAggregate(a, root);
  BOOST_TEST(test_util::ReadText(root / "curve-CartPole-v1-sac-rl-zoo.dat") ==
             rl::SweepCurveData(zoo));
  BOOST_TEST(fs::exists(root / "curve-CartPole-v1-sac.dat"));

  // A tuned group without finished runs is no baseline: the untuned sac is, with no second line.
  std::vector<rl::SweepRun> runs;
  for (const auto& [label, group] : env.agents) {
    for (rl::SweepRun run : group.runs) {
      if (label == "sac (rl-zoo)") run.status = "stopped";
      runs.push_back(run);
    }
  }
  const rl::SweepAggregate stopped = rl::AggregateRuns(runs);
  const rl::SweepEnv& fallback = stopped.envs.at(c);
  BOOST_TEST(fallback.baseline == "sac");
  BOOST_TEST(fallback.speedup.value == 25000.0 / 30.0);
  BOOST_TEST(!fallback.untuned_speedup);
  BOOST_TEST(!Contains(rl::SweepEnvMarkdown(fallback), "against the untuned"));
}

// Summaries of binaries before the compute keys and the presets (no "updates",
// "model_parameters", "hyperparameters") aggregate as before: the label is the agent, no run
// counts for the updates, the table's updates cell is "-" and the compute cell has the seconds
// alone; the JSON has the new keys, empty or null.
BOOST_AUTO_TEST_CASE(summaries_without_the_new_keys_aggregate_as_before) {
  TempDir temp("sindy_rl_sweep");
  const fs::path root = temp / "sweep";
  const std::string p = "Pendulum-v1";
  WriteRun(root, p, "sac", 0, "finished", 10, {{1000, 0, -1000, 1, 1}, {2000, 0, -150, 1, 2}});
  WriteRun(root, p, "sac", 1, "finished", 30, {{1000, 0, -150, 1, 1}, {2000, 0, -150, 1, 2}});
  WriteRun(root, p, "dyna-sindy", 0, "finished", 5, {{20, 0, -1000, 1, 1}, {20, 1000, -150, 1, 2}},
           std::nullopt, std::string("free-run"));
  const rl::SweepRun read = rl::ReadSweepRun(root / p / "sac" / "seed0");
  BOOST_TEST(read.hyperparameters == "default");
  BOOST_TEST(!read.updates);
  BOOST_TEST(!read.model_parameters);
  BOOST_TEST(rl::SweepAgentLabel(read) == "sac");
  const rl::SweepAggregate a = rl::AggregateSweep(root);
  const rl::SweepEnv& env = a.envs.at(p);
  BOOST_TEST_REQUIRE(env.agents.size() == 2u);
  const rl::SweepGroup& sac = env.agents.at("sac");
  BOOST_TEST(sac.agent == "sac");
  BOOST_TEST(sac.run_agent == "sac");
  BOOST_TEST(sac.updates.count == 0u);
  BOOST_TEST(sac.updates.values.empty());
  BOOST_TEST(sac.model_parameters.count == 0u);
  BOOST_TEST(sac.real_steps_to_threshold.values == (std::vector<double>{2000, 1000}));
  BOOST_TEST(env.baseline == "sac");
  BOOST_TEST(env.speedup.value == 1500.0 / 20.0);
  BOOST_TEST(env.speedup.baseline_runs == 2u);
  BOOST_TEST(!env.untuned_speedup);
  BOOST_TEST((env.mbpo_speedup.kind == rl::SweepSpeedup::Kind::kUndefined));
  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(Contains(md,
                      "| sac | 2 | 2/2 | - | 1,500 ± 500 | 0 ± 0 | 1.5 ± 0.5 | 1,500 ± 500 "
                      "(2/2) | 20 ± 10 | - | -150 ± 0 |\n"));
  BOOST_TEST(Contains(md, "| 5 s / 20 s / - |\n"));
  BOOST_TEST(Contains(md, "Speedup in real steps to threshold (sac / dyna-sindy): 75×"));
  BOOST_TEST(!Contains(md, "parameters\n"));
  const nlohmann::json j = nlohmann::json::parse(rl::SweepAggregateJson(a));
  const nlohmann::json& group = j["envs"][p]["agents"]["sac"];
  BOOST_TEST(group["updates"]["count"] == 0);
  BOOST_TEST(group["updates"]["mean"].is_null());
  BOOST_TEST(group["per_run"][0]["updates"].is_null());
  BOOST_TEST(group["hyperparameters"] == "default");
  BOOST_TEST(j["envs"][p]["speedup"]["sac_runs"] == 2);
  BOOST_TEST(j["envs"][p]["mbpo_speedup"]["kind"] == "undefined");
}

// Updates per run: statistics over the finished runs that recorded them, in their seeds' order;
// the tables say how many did. sac seeds 0, 1, 2 recorded 100, none and 300: mean 200,
// population std 100, the table's cell "200 ± 100 (2/3)".
BOOST_AUTO_TEST_CASE(updates_statistics_are_over_the_runs_that_recorded_them) {
  std::vector<rl::SweepRun> runs;
  const std::optional<double> updates[3] = {100.0, std::nullopt, 300.0};
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    rl::SweepRun run;
    run.env = "Pendulum-v1";
    run.agent = "sac";
    run.seed = seed;
    run.wall_seconds = 4.0;
    run.updates = updates[seed];
    run.curve = {{100, 0, -150, 0, 1}};
    runs.push_back(run);
  }
  rl::SweepRun stopped = runs[0];  // not finished: not counted
  stopped.seed = 3;
  stopped.status = "stopped";
  stopped.updates = 1e6;
  runs.push_back(stopped);
  const rl::SweepAggregate a = rl::AggregateRuns(runs);
  const rl::SweepGroup& sac = a.envs.at("Pendulum-v1").agents.at("sac");
  BOOST_TEST(sac.updates.count == 2u);
  BOOST_TEST(sac.updates.values == (std::vector<double>{100, 300}));
  BOOST_TEST(sac.updates.mean == 200.0);
  BOOST_TEST(sac.updates.std == 100.0);
  BOOST_TEST(sac.updates.median == 200.0);
  BOOST_TEST(*sac.results[0].updates == 100.0);
  BOOST_TEST(!sac.results[1].updates);
  const std::string md = rl::SweepSummaryMarkdown(a);
  BOOST_TEST(Contains(md, "| 4 ± 0 | 200 ± 100 (2/3) | -150 ± 0 |\n"));
  BOOST_TEST(Contains(md, "| - / 4 s, 200 updates (2/3) / - |\n"));
  BOOST_TEST(Contains(md, "| wall s per run | updates per run | final return |\n"));
}

// The label of a run with any preset, and the names it gives to files: a curve file name keeps
// letters, digits, '.', '_' and '-' and makes every other run of characters one '-'; the plot
// script quotes the label as gnuplot reads it (a quote doubled inside '...').
BOOST_AUTO_TEST_CASE(labels_with_spaces_and_parentheses_make_safe_file_names) {
  BOOST_TEST(rl::SweepAgentLabel("sac", "default") == "sac");
  BOOST_TEST(rl::SweepAgentLabel("sac", "") == "sac");
  BOOST_TEST(rl::SweepAgentLabel("sac", "rl-zoo") == "sac (rl-zoo)");
  BOOST_TEST(rl::SweepAgentLabel("mbpo", "my preset/2") == "mbpo (my preset/2)");
  std::vector<rl::SweepRun> runs;
  for (const char* preset : {"rl-zoo", "my preset/2", "it's"}) {
    rl::SweepRun run;
    run.env = "Pendulum-v1";
    run.agent = "sac";
    run.hyperparameters = preset;
    run.curve = {{100, 0, -150, 0, 1}};
    runs.push_back(run);
  }
  const rl::SweepAggregate a = rl::AggregateRuns(runs);
  const rl::SweepEnv& env = a.envs.at("Pendulum-v1");
  BOOST_TEST(rl::SweepCurveDataName(env.agents.at("sac (rl-zoo)")) ==
             "curve-Pendulum-v1-sac-rl-zoo.dat");
  BOOST_TEST(rl::SweepCurveDataName(env.agents.at("sac (my preset/2)")) ==
             "curve-Pendulum-v1-sac-my-preset-2.dat");
  BOOST_TEST(rl::SweepCurveDataName(env.agents.at("sac (it's)")) ==
             "curve-Pendulum-v1-sac-it-s.dat");
  const std::string gp = rl::SweepPlotScript(env);
  BOOST_TEST(Contains(gp, "set terminal pngcairo noenhanced "));
  BOOST_TEST(Contains(gp,
                      "'curve-Pendulum-v1-sac-it-s.dat' using 1:3:4 with yerrorlines title "
                      "'sac (it''s) (1 seeds)'"));
  BOOST_TEST(Contains(gp,
                      "'curve-Pendulum-v1-sac-my-preset-2.dat' using 2:3:4 with yerrorlines "
                      "title 'sac (my preset/2) (1 seeds)'"));
  BOOST_TEST(Contains(rl::SweepEnvMarkdown(env), "| sac (my preset/2) | 1 | 1/1 |"));
}

// The overview's "without the gate's real steps" cell: dyna-sindy's real steps to threshold less
// its gate's, per run: seeds at 1,220 and 1,230 real steps with gates of 1,200 give 20 and 30
// (25 ± 5); sac (rl-zoo) reaches it at 3,000 and 4,000 (3,500): 3,500 / 25 = 140×; mbpo at
// 2,500: 100×. With the validation gate counted the ratio is 3,500 / 1,225 = 2.857×.
BOOST_AUTO_TEST_CASE(overview_gives_the_ratio_without_the_gates_real_steps) {
  TempDir temp("sindy_rl_sweep");
  const fs::path root = temp.path();
  const std::string env = "Pendulum-v1";
  // dyna-sindy: first evaluation at R + gate steps reaching the threshold.
  const std::vector<Row> dyna0 = {{1220, 0, -150, 0, 1}};
  const std::vector<Row> dyna1 = {{1230, 0, -150, 0, 1}};
  WriteRunWith(root, env, "dyna-sindy", "dyna-sindy", 0, 5, dyna0,
               {{"gate", "validation"}, {"gate_real_steps", 1200}});
  WriteRunWith(root, env, "dyna-sindy", "dyna-sindy", 1, 5, dyna1,
               {{"gate", "validation"}, {"gate_real_steps", 1200}});
  WriteRunWith(root, env, "sac", "zoo", 0, 5, {{1000, 0, -900, 0, 1}, {3000, 0, -150, 0, 2}},
               {{"hyperparameters", "rl-zoo"}});
  WriteRunWith(root, env, "sac", "zoo2", 1, 5, {{1000, 0, -900, 0, 1}, {4000, 0, -150, 0, 2}},
               {{"hyperparameters", "rl-zoo"}});
  WriteRunWith(root, env, "mbpo", "mbpo", 0, 5, {{2500, 0, -150, 0, 1}}, {});
  const rl::SweepAggregate a = rl::AggregateSweep(root);
  const std::string overview = rl::SweepOverviewMarkdown(a);
  BOOST_TEST(Contains(overview, "| without the gate's real steps: dyna-sindy (ratio vs sac / "
                                "mbpo) | wall s and updates per run"));
  BOOST_TEST(Contains(overview, "| 2.857× | 60× |"), overview);
  BOOST_TEST(Contains(overview, "| 25 ± 5 (140× / 100×) |"), overview);
  // An mbpo that never reaches the threshold in its 10,000 real steps: 10,000 / 25 = 400 is a
  // lower bound, as in the ratio column ("> 8.163×" = 10,000 / 1,225 with the gate).
  TempDir never("sindy_rl_sweep");
  WriteRunWith(never.path(), env, "dyna-sindy", "dyna-sindy", 0, 5, dyna0,
               {{"gate", "validation"}, {"gate_real_steps", 1200}});
  WriteRunWith(never.path(), env, "dyna-sindy", "dyna-sindy", 1, 5, dyna1,
               {{"gate", "validation"}, {"gate_real_steps", 1200}});
  WriteRunWith(never.path(), env, "mbpo", "mbpo", 0, 5, {{5000, 0, -900, 0, 1}, {10000, 0, -800, 0, 2}},
               {});
  const std::string bound = rl::SweepOverviewMarkdown(rl::AggregateSweep(never.path()));
  BOOST_TEST(Contains(bound, "| > 8.163× | 40× |"), bound);
  BOOST_TEST(Contains(bound, "| 25 ± 5 (- / > 400×) |"), bound);
  // Without any gate step there is nothing to remove.
  TempDir other("sindy_rl_sweep");
  WriteRunWith(other.path(), env, "dyna-sindy", "dyna-sindy", 0, 5, {{20, 0, -150, 0, 1}},
               {{"gate", "free-run"}, {"gate_real_steps", 0}});
  const std::string free_run = rl::SweepOverviewMarkdown(rl::AggregateSweep(other.path()));
  BOOST_TEST(Contains(free_run, "| -150 ± 0 / - | - | 5 s / - / - |"), free_run);
}

BOOST_AUTO_TEST_SUITE_END()
