#pragma once
// The aggregation of a sweep: many `sindy train` run directories (env × agent × seed, as
// `sindy sweep` lays them out in DIR/ENV/AGENT/seedS, though any layout below DIR will do) merged
// into per-(env, agent) statistics, and their renderings: the aggregate curve (aggregate.csv),
// the summary (summary.md, whose overview table is the README's), the plot scripts and a JSON
// document. `sindy sweep --aggregate DIR` is AggregateSweep + WriteSweepAggregate.
//
// Groups: the runs of one env are grouped by their label, the summary's "agent" when its
// "hyperparameters" is "default" (or absent, null or empty, as in summaries of older binaries),
// else
// `agent + " (" + hyperparameters + ")"`: "sac", "sac (rl-zoo)", "mbpo", "dyna-sindy". The label is
// what every table, curve file (SweepCurveDataName makes it a safe file name), plot and the JSON
// show. Runs with other settings, e.g. SAC with rl-baselines3-zoo's tuned ones, are therefore a
// group of their own next to the default ones.
//
// Definitions (per env and group, over its finished runs, summary.json status "finished"; other
// runs, e.g. "stopped" or "model_rejected", are listed apart and not averaged):
//  - threshold of a run: the one its summary.json recorded, else the env's comparison threshold
//    from the protocol table (envs::EnvProtocol::comparison_threshold: CartPole 475, Pendulum
//    -200, MountainCar 90, InvertedPendulum 950); envs without a protocol and no recorded
//    threshold have none;
//  - real steps: every step on the real env the run counted (its learning_curve.csv): for
//    dyna-sindy the SINDy data, any fine-tuning episodes and the steps its gate took to check the
//    model (the validation gate's fresh test rollouts), as summary.json's "gate" and
//    "gate_real_steps" name and count them (runs of older binaries recorded neither, and did not
//    count the gate's steps: they are shown as "gate not recorded"; sac and mbpo have no gate);
//  - real steps to threshold: the real steps at the run's first evaluation whose mean return
//    reaches (>=) its threshold; model steps and wall seconds at the same evaluation; over the
//    runs that reached it (`reached` of `runs`);
//  - real steps to stay solved: the real steps at the run's first evaluation after which its mean
//    return never drops below the threshold again (rl/metrics.hpp); none when its last evaluation
//    is below it; over the runs that stay solved (`stayed_solved` of `runs`);
//  - final return: the mean return of the run's last evaluation;
//  - updates: summary.json's "updates", the agent's gradient updates over the whole run (SAC's
//    on real data, dyna-sindy's on model data, mbpo's on mixed batches); over the runs that
//    recorded it (binaries before mbpo did not);
//  - model parameters: summary.json's "model_parameters", the size of a learned network model
//    (mbpo's ensemble); over the runs that recorded a positive count (other agents record 0);
//  - the curve: per evaluation point i that every run has (evaluations come every
//    --eval-interval training steps, so point i is the same training budget in every seed), the
//    means over seeds of real steps, model steps and wall seconds, and the mean and population
//    std over seeds of the evaluation return;
//  - the speedup of an agent over a baseline (SweepSpeedupOver): the baseline's mean real steps
//    to threshold over the agent's; when no baseline run reached the threshold, bounded below by
//    the real steps of the baseline's shortest run over the agent's mean. The stays-solved
//    speedup is the same with the real steps to stay solved. Per env, dyna-sindy's speedups:
//     - SAC (SweepEnv::speedup): the baseline is the tuned "sac (rl-zoo)" group when the env has
//       finished runs of it, else the default "sac" (SweepEnv::baseline names the one used);
//       with the tuned one, the speedup over the untuned "sac" is given too
//       (SweepEnv::untuned_speedup);
//     - mbpo (SweepEnv::mbpo_speedup), next to the paper's speedup over MBPO;
//     - in the overview, the same ratios without the gate's real steps (the paper has no
//       gate): per dyna-sindy run that reached the threshold and recorded its gate's steps, its
//       real steps to threshold less them (the gate's test rollouts come before any training
//       and train nothing), mean ± std, and the baseline's and mbpo's mean real steps to
//       threshold over that mean ("> B/mean" when no run of theirs reached it, B the shortest
//       budget, as the lower bounds above); "-" when no such run took a gate step.
// Statistics: population std (ddof 0); median and quartiles by linear interpolation between the
// order statistics (NumPy's default: the p-quantile of the sorted x_0..x_{n-1} is at position
// p·(n − 1)).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace rl {

/// One row of a run's learning_curve.csv, as read (the step counts stay the file's numbers).
struct SweepPoint {
  double real_steps = 0.0;
  double model_steps = 0.0;
  double return_mean = 0.0;
  double return_std = 0.0;
  double wall_seconds = 0.0;
};

/// A run directory as the aggregation reads it back: from summary.json its "env", "agent",
/// "seed", "wall_seconds", "status" (any text; "finished" when absent), "threshold" (null or
/// absent: none) and, where present, "gate", "gate_real_steps", "updates", "model_parameters" and
/// "hyperparameters", and its learning_curve.csv. Every other key is ignored, so summaries of
/// older or newer binaries read as long as the required ones are there; a present key of the
/// wrong type is an error.
struct SweepRun {
  std::filesystem::path dir;
  std::string env;
  /// summary.json's "agent": "dyna-sindy", "sac", "mbpo" (any text is accepted).
  std::string agent;
  /// summary.json's "hyperparameters", the preset the agent was trained with: "default" (also
  /// when the key is absent, null or empty) or e.g. "rl-zoo" (rl-baselines3-zoo's tuned SAC
  /// settings); any other text is kept as it is. It makes the run's group label
  /// (SweepAgentLabel).
  std::string hyperparameters = "default";
  std::uint64_t seed = 0;
  std::string status = "finished";
  std::optional<double> threshold;
  double wall_seconds = 0.0;
  /// summary.json's "gate": the gate's name ("validation", "free-run", "none"), "" for null (sac);
  /// none when the key is absent (binaries from before the gate's real steps were counted).
  std::optional<std::string> gate;
  /// summary.json's "gate_real_steps" (included in the curve's real steps); none when absent.
  std::optional<double> gate_real_steps;
  /// summary.json's "updates": the agent's gradient updates over the run; none when absent
  /// (binaries before mbpo).
  std::optional<double> updates;
  /// summary.json's "model_parameters": the parameters of the run's learned network model (mbpo's
  /// ensemble; 0 for agents without one); none when absent.
  std::optional<double> model_parameters;
  std::vector<SweepPoint> curve;
};

/// The label a run is grouped under (SweepGroup::agent): `agent` when `hyperparameters` is
/// "default" or empty, else `agent + " (" + hyperparameters + ")"`, e.g. "sac (rl-zoo)".
std::string SweepAgentLabel(const std::string& agent, const std::string& hyperparameters);
/// The label of a run: SweepAgentLabel(run.agent, run.hyperparameters).
std::string SweepAgentLabel(const SweepRun& run);

/// Reads the run in `dir` (dir/summary.json and dir/learning_curve.csv). Throws
/// std::runtime_error naming the file at fault: "DIR/summary.json: missing", a JSON error or a
/// missing/mistyped key ("DIR/summary.json: [json.exception...] key 'env' not found"),
/// "DIR/learning_curve.csv: missing (...)", a CSV error or a missing column
/// ("DIR/learning_curve.csv:1: no column 'return_mean'").
SweepRun ReadSweepRun(const std::filesystem::path& dir);

/// Every summary.json below `dir` (recursively), sorted by path.
std::vector<std::filesystem::path> FindRunSummaries(const std::filesystem::path& dir);

/// A sample's summary statistics; every number is NaN for an empty sample.
struct SweepStats {
  /// The values in the order of the runs they come from (by seed).
  std::vector<double> values;
  std::size_t count = 0;
  double mean = std::numeric_limits<double>::quiet_NaN();
  double std = std::numeric_limits<double>::quiet_NaN();  // population (ddof 0)
  double median = std::numeric_limits<double>::quiet_NaN();
  double q1 = std::numeric_limits<double>::quiet_NaN();  // first quartile
  double q3 = std::numeric_limits<double>::quiet_NaN();  // third quartile
  double min = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
};
/// The statistics of `values` (definitions in the header comment).
SweepStats Summarize(std::vector<double> values);
/// The p-quantile (0 <= p <= 1) of `values` by linear interpolation between order statistics;
/// NaN when empty. Throws std::invalid_argument for p outside [0, 1].
double Quantile(std::vector<double> values, double p);

/// A finished run's results against its threshold.
struct SweepRunResult {
  std::uint64_t seed = 0;
  std::filesystem::path dir;
  /// The run's threshold: its own, else the env's protocol's (none for unknown envs).
  std::optional<double> threshold;
  /// The first evaluation that reached the threshold (its index in the curve), and the real
  /// steps, model steps and wall seconds there; all empty when not reached.
  std::optional<std::size_t> threshold_point;
  std::optional<double> real_steps_to_threshold;
  std::optional<double> model_steps_to_threshold;
  std::optional<double> wall_seconds_to_threshold;
  /// The evaluation from which the run stays solved (its index in the curve) and the real steps
  /// there; both empty when its last evaluation is below the threshold (or it has none).
  std::optional<std::size_t> stay_solved_point;
  std::optional<double> real_steps_to_stay_solved;
  /// The last evaluation's mean return (none without evaluations).
  std::optional<double> final_return;
  double wall_seconds = 0.0;
  /// The real steps of the run's last evaluation (its budget; none without evaluations).
  std::optional<double> real_steps;
  /// The run's gate and the real steps it took, as SweepRun has them.
  std::optional<std::string> gate;
  std::optional<double> gate_real_steps;
  /// The run's gradient updates and model parameters, as SweepRun has them.
  std::optional<double> updates;
  std::optional<double> model_parameters;
};

/// One point of the aggregate curve: means over seeds, and the return's population std.
struct SweepCurvePoint {
  double real_steps = 0.0;
  double model_steps = 0.0;
  double return_mean = 0.0;
  double return_std = 0.0;
  double wall_seconds = 0.0;
};

/// One env and group of runs (one agent with one hyperparameter preset).
struct SweepGroup {
  std::string env;
  /// The group's label (SweepAgentLabel): "dyna-sindy", "sac", "sac (rl-zoo)", "mbpo". The tables,
  /// plots, aggregate.csv's "agent" column and the JSON's keys show it; SweepEnv::agents is keyed
  /// by it.
  std::string agent;
  /// Its runs' summary.json "agent" ("sac" for "sac (rl-zoo)") and "hyperparameters" ("rl-zoo").
  std::string run_agent;
  std::string hyperparameters = "default";
  /// The finished runs, by seed (runs of the same seed in path order), and their results.
  std::vector<SweepRun> runs;
  std::vector<SweepRunResult> results;
  /// The runs whose status is not "finished" (rejected, stopped...), in path order.
  std::vector<SweepRun> not_finished;
  /// The threshold of the last finished run (by seed), as SweepRunResult::threshold.
  std::optional<double> threshold;
  /// Over the finished runs that reached their threshold.
  SweepStats real_steps_to_threshold;
  SweepStats model_steps_to_threshold;
  SweepStats wall_seconds_to_threshold;
  /// Over the finished runs that stay solved.
  SweepStats real_steps_to_stay_solved;
  /// Over every finished run.
  SweepStats wall_seconds;
  /// Gradient updates per run, over the finished runs that recorded them (SweepRun::updates).
  SweepStats updates;
  /// The learned model's parameters, over the finished runs that recorded a positive count (mbpo's;
  /// empty for agents without a network model and for older summaries).
  SweepStats model_parameters;
  /// Over the finished runs with at least one evaluation.
  SweepStats final_return;
  /// The gates of the finished runs that recorded one (distinct names, by seed; empty for sac and
  /// mbpo), the real steps they took (over the runs that recorded them), and how many finished
  /// runs of an agent other than sac and mbpo (which have no gate) recorded no gate (older
  /// binaries, whose gate's steps are not counted).
  std::vector<std::string> gates;
  SweepStats gate_real_steps;
  std::size_t gate_not_recorded = 0;
  /// The real steps of the shortest finished run (its last evaluation); infinity when no
  /// finished run has an evaluation.
  double shortest_budget = std::numeric_limits<double>::infinity();
  /// The aggregate curve over the evaluation points every finished run has.
  std::vector<SweepCurvePoint> curve;

  std::size_t reached() const { return real_steps_to_threshold.count; }
  std::size_t not_reached() const { return runs.size() - reached(); }
  std::size_t stayed_solved() const { return real_steps_to_stay_solved.count; }
};

/// The speedup of an agent over a baseline (two groups of one env, by label) in real steps to
/// threshold or to stay solved (SweepSpeedupMetric).
struct SweepSpeedup {
  enum class Kind {
    /// Not defined: needs both groups, the agent with at least one seed at the threshold (or
    /// that stayed solved), the baseline with at least one finished run.
    kUndefined,
    /// value = the baseline's mean real steps / the agent's.
    kRatio,
    /// No baseline run reached the threshold: value = the baseline's shortest budget (real steps)
    /// / the agent's mean real steps, a lower bound.
    kLowerBound,
    /// No baseline run reached the threshold and none has an evaluation: no bound.
    kNoBaselineEvaluations,
  };
  Kind kind = Kind::kUndefined;
  double value = std::numeric_limits<double>::quiet_NaN();  // NaN unless kRatio or kLowerBound
  /// The labels of the two groups compared, e.g. "sac (rl-zoo)" and "dyna-sindy" (set even when
  /// kUndefined).
  std::string baseline;
  std::string agent;
  /// The baseline group's summary.json "agent" ("sac" for "sac (rl-zoo)"; empty when the group is
  /// missing), which the JSON's name of kNoBaselineEvaluations carries: "no_sac_evaluations".
  std::string baseline_agent;
  /// kRatio: some run of either group did not reach the threshold (the ratio is over those that
  /// did only); kLowerBound: some run of the agent did not.
  bool partial = false;
  /// When both groups ran: how many finished baseline runs, and the shortest's budget in real
  /// steps (SweepGroup::shortest_budget); the note of kLowerBound names them.
  std::size_t baseline_runs = 0;
  double baseline_budget = std::numeric_limits<double>::quiet_NaN();
};

/// What a speedup compares: real steps to threshold (first crossing), or to stay solved.
enum class SweepSpeedupMetric { kThreshold, kStaySolved };

/// One env: its agents, threshold and the comparison.
struct SweepEnv {
  std::string env;
  /// The threshold shown for the env: the last defined one over its agents (in name order) and
  /// finished runs (by seed); none when no finished run has one.
  std::optional<double> threshold;
  /// From the protocol table (envs::FindProtocol): the issue's goal for dyna-sindy ("20 real
  /// steps, no fine-tuning"; empty for envs without a protocol), the paper's speedup over SAC
  /// ("60×"; "-" without a protocol) and over MBPO ("40×"; "-" where the paper has none or
  /// without a protocol).
  std::string goal;
  std::string paper_speedup;
  std::string paper_mbpo_speedup;
  /// By group label (SweepGroup::agent).
  std::map<std::string, SweepGroup> agents;
  /// The SAC group dyna-sindy is compared with: "sac (rl-zoo)" (the tuned settings) when the env
  /// has a group of that label with at least one finished run, else "sac" (also when there is no
  /// sac run at all).
  std::string baseline;
  /// dyna-sindy over `baseline`: in real steps to threshold (first crossing), and in real steps
  /// to stay solved.
  SweepSpeedup speedup;
  SweepSpeedup stay_solved_speedup;
  /// dyna-sindy over the untuned "sac" in real steps to threshold, when `baseline` is another
  /// group and the env has a "sac" group; none otherwise.
  std::optional<SweepSpeedup> untuned_speedup;
  /// dyna-sindy over "mbpo": in real steps to threshold and to stay solved (kUndefined without
  /// mbpo runs).
  SweepSpeedup mbpo_speedup;
  SweepSpeedup mbpo_stay_solved_speedup;
};

/// The speedup of group `agent` over group `baseline` of `env` (labels, SweepEnv::agents) in the
/// `metric`'s real steps, as the header comment defines it; kUndefined when either is missing.
SweepSpeedup SweepSpeedupOver(const SweepEnv& env, const std::string& baseline,
                              const std::string& agent,
                              SweepSpeedupMetric metric = SweepSpeedupMetric::kThreshold);

/// A whole sweep, by env id.
struct SweepAggregate {
  std::map<std::string, SweepEnv> envs;
};

/// Aggregates runs (any order; grouped by their env and label, SweepAgentLabel).
SweepAggregate AggregateRuns(std::vector<SweepRun> runs);
/// Reads every run below `dir` (FindRunSummaries, ReadSweepRun) and aggregates them. Throws
/// std::invalid_argument "DIR: not a directory" or "DIR: no summary.json below it (...)", and
/// ReadSweepRun's errors. Reads only; nothing is written.
SweepAggregate AggregateSweep(const std::filesystem::path& dir);

// --- Renderings (the files `sindy sweep --aggregate` writes) -----------------------------------

/// aggregate.csv: env,agent,point,seeds,real_steps,model_steps,return_mean,return_std,
/// wall_seconds, one row per aggregate curve point, envs and groups in name order; "agent" is the
/// group's label ("sac (rl-zoo)").
std::string SweepCurveCsv(const SweepAggregate& aggregate);
/// curve-ENV-AGENT.dat, the plot's data: per curve point "real real+model return_mean return_std".
std::string SweepCurveData(const SweepGroup& group);
/// The name of that file: "curve-ENV-AGENT.dat", ENV and AGENT (the label) reduced to letters,
/// digits, '.', '_' and '-', every run of other characters one '-' and none at either end:
/// "curve-Pendulum-v1-sac-rl-zoo.dat" for "sac (rl-zoo)". (Labels that differ only in those
/// characters share a name.)
std::string SweepCurveDataName(const SweepGroup& group);
/// ENV.gp: a gnuplot script drawing ENV.png from the .dat files, the curves against real steps
/// (log scale) and against training steps, with the threshold; one curve per group, titled with
/// its label and seeds ("sac (rl-zoo) (10 seeds)"). Strings are single-quoted (a quote doubled)
/// and the terminal is noenhanced, so labels print as they are.
std::string SweepPlotScript(const SweepEnv& env);
/// The gate of a group in words, as the tables show it: "validation gate, 1,200 ± 0 real steps",
/// "free-run gate, no real steps", "gate not recorded", several gates joined by " / "; "" for a
/// group without gates (sac).
std::string SweepGateText(const SweepGroup& group);
/// The overview table, one row per env ("## Dyna-SINDy against SAC and MBPO" and the table the
/// README shows), its columns: env (goal for dyna-sindy) | dyna-sindy: real steps to threshold
/// (the gate's included; which gate) | sac: real steps to threshold (its preset when tuned) |
/// ratio | paper | mbpo: real steps to threshold | ratio vs mbpo | paper vs mbpo | real steps to
/// stay solved, dyna-sindy / sac (ratio) | wall s to threshold, dyna-sindy / sac | final return,
/// dyna-sindy / sac | wall s and updates per run, dyna-sindy / sac / mbpo. "sac" is the env's
/// baseline (SweepEnv::baseline), its cells naming the preset when it is the tuned group
/// ("3,500 ± 500 (10/10; rl-zoo)"); "ratio" is SweepEnv::speedup, "ratio vs mbpo"
/// SweepEnv::mbpo_speedup. dyna-sindy's real steps include its gate's, and its cell names the
/// gate. An env without mbpo runs has "-" in the three mbpo cells; a group without runs "-" in
/// its part of the compute cell, which reads "247 s, 18,900 updates" (means per run; "(k/n)"
/// when only k of n runs recorded their updates, the seconds alone when none did).
std::string SweepOverviewMarkdown(const SweepAggregate& aggregate);
/// One env's section of summary.md: per group (by label), runs, reached, the gate, the steps and
/// seconds to threshold, the real steps to stay solved, wall seconds per run, updates per run
/// ("(k/n)" when only k of n runs recorded them), final return; the runs not finished; the
/// learned models' size ("mbpo: model of 862,464 parameters"); the speedups over the baseline
/// (first crossing, stays solved), over the untuned sac ("... against the untuned sac (sac /
/// dyna-sindy): ...") when the baseline is the tuned group, and over mbpo (both metrics, with the
/// paper's) when the env has an mbpo group; a link to ENV.png when `plotted`.
std::string SweepEnvMarkdown(const SweepEnv& env, bool plotted = false);
/// summary.md: the definitions, the overview, then every env's section (with a link to the plot
/// of the envs in `plotted`).
std::string SweepSummaryMarkdown(const SweepAggregate& aggregate,
                                 const std::set<std::string>& plotted = {});
/// The aggregate as JSON: {"envs": {ENV: {"threshold", "goal", "paper_speedup",
/// "paper_mbpo_speedup", "baseline" (the label "speedup" is against), "speedup": SPEEDUP,
/// "stay_solved_speedup": SPEEDUP, "untuned_speedup": SPEEDUP or null, "mbpo_speedup": SPEEDUP,
/// "mbpo_stay_solved_speedup": SPEEDUP, "agents": {LABEL: {"runs", "agent" (summary.json's),
/// "hyperparameters", "reached", "stayed_solved", "not_finished", "real_steps_to_stay_solved":
/// {...}, "real_steps_to_threshold": {"count", "mean", "std", "median", "q1", "q3", "min", "max",
/// "values"}, ..., "updates": {...}, "model_parameters": {...}, "gates": [NAME, ...],
/// "gate_real_steps": {...}, "gate_not_recorded": N, "per_run": [... "gate", "gate_real_steps",
/// "updates", "model_parameters" ...], "curve": [...]}}}}}, where SPEEDUP is {"kind" ("ratio",
/// "lower_bound", "no_sac_evaluations" / "no_mbpo_evaluations", "undefined"), "value",
/// "partial", "baseline", "agent", "baseline_runs", "baseline_budget"} and, in the speedups over
/// a SAC group ("speedup", "stay_solved_speedup", "untuned_speedup"), the same two numbers as
/// "sac_runs" and "sac_budget" too. Undefined numbers are null.
std::string SweepAggregateJson(const SweepAggregate& aggregate);

/// Writes what `sindy sweep --aggregate` writes into `dir`: per env and group
/// curve-ENV-AGENT.dat (SweepCurveDataName), per env ENV.gp and, when gnuplot is installed,
/// ENV.png; then aggregate.csv and summary.md (each atomically). Returns summary.md's text.
std::string WriteSweepAggregate(const SweepAggregate& aggregate, const std::filesystem::path& dir);

}  // namespace rl
