#include "rl/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "envs/protocol.hpp"
#include "rl/metrics.hpp"
#include "sysid/csv.hpp"
#include "sysid/files.hpp"

namespace rl {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Per env, what the comparison is measured against, from the protocol table (envs/protocol.hpp,
// the one validate and train read): the threshold for runs that recorded none (the issue's;
// Pendulum has no reward_threshold), the goal for dyna-sindy (real-step budgets) and the
// paper's speedups of Dyna-SINDy over SAC and over MBPO in real steps (Arora, da Silva & Moss
// 2022). Envs without a protocol (names read from summary files) have none of them.
std::optional<double> DefaultThreshold(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? std::optional<double>(protocol->comparison_threshold) : std::nullopt;
}
std::string PaperSpeedup(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? protocol->paper_speedup : "-";
}
std::string PaperMbpoSpeedup(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? protocol->paper_mbpo_speedup : "-";
}

std::string Goal(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? protocol->Goal() : "";
}

// The group labels the comparisons look for: dyna-sindy against the SAC baselines (the tuned
// one and the default one) and against MBPO.
constexpr char kDynaSindy[] = "dyna-sindy";
constexpr char kSac[] = "sac";
constexpr char kTunedSac[] = "sac (rl-zoo)";
constexpr char kMbpo[] = "mbpo";

// Mean and population standard deviation (ddof 0) of the values, summed in their order.
std::pair<double, double> MeanStd(const std::vector<double>& values) {
  if (values.empty()) return {kNaN, kNaN};
  double mean = 0.0;
  for (const double v : values) mean += v;
  mean /= static_cast<double>(values.size());
  double var = 0.0;
  for (const double v : values) var += (v - mean) * (v - mean);
  return {mean, std::sqrt(var / static_cast<double>(values.size()))};
}

// The p-quantile of sorted values.
double SortedQuantile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return kNaN;
  const double position = p * static_cast<double>(sorted.size() - 1);
  const std::size_t below = static_cast<std::size_t>(std::floor(position));
  if (below + 1 >= sorted.size()) return sorted.back();
  const double fraction = position - static_cast<double>(below);
  return sorted[below] + fraction * (sorted[below + 1] - sorted[below]);
}

// Four significant digits: 0.09034, 1500, 6.173e+07.
std::string Number(double value) {
  std::ostringstream out;
  out << std::setprecision(4) << value;
  return out.str();
}

// Mean ± std of the values ("-" for none).
std::string MeanStdText(const SweepStats& stats) {
  if (stats.count == 0) return "-";
  return Number(stats.mean) + " ± " + Number(stats.std);
}

// An integer with thousands separators: 27000 -> "27,000" (rounded to the nearest).
std::string Grouped(double value) {
  if (!std::isfinite(value)) return "-";
  const long long rounded = std::llround(value);
  const std::string digits = std::to_string(rounded < 0 ? -rounded : rounded);
  std::string text = rounded < 0 ? "-" : "";
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) text.push_back(',');
    text.push_back(digits[i]);
  }
  return text;
}

// Mean ± std of step counts, rounded, with thousands separators ("-" for none).
std::string StepsText(const SweepStats& stats) {
  if (stats.count == 0) return "-";
  return Grouped(stats.mean) + " ± " + Grouped(stats.std);
}

// A label inside a Markdown table cell: a '|' would end the cell.
std::string CellText(const std::string& text) {
  std::string cell;
  for (const char c : text) {
    if (c == '|') cell += '\\';
    cell += c;
  }
  return cell;
}

// A gnuplot single-quoted string: inside one, only a quote is special, written twice.
std::string GnuplotString(const std::string& text) {
  std::string quoted = "'";
  for (const char c : text) {
    quoted += c;
    if (c == '\'') quoted += '\'';
  }
  return quoted + "'";
}

// A part of a file name: letters, digits, '.', '_' and '-' are kept, every run of other
// characters (spaces, parentheses, slashes) becomes one '-', dropped at either end:
// "sac (rl-zoo)" -> "sac-rl-zoo".
std::string FileNamePart(const std::string& text) {
  std::string part;
  bool pending = false;
  for (const char c : text) {
    const bool kept = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                      c == '.' || c == '_' || c == '-';
    if (!kept) {
      pending = true;
      continue;
    }
    if (pending && !part.empty()) part += '-';
    pending = false;
    part += c;
  }
  return part;
}

// The summary.json keys the aggregation reads.
void ReadSummary(const fs::path& path, SweepRun& run) {
  std::ifstream in(path);
  try {
    const json summary = json::parse(in);
    run.env = summary.at("env").get<std::string>();
    run.agent = summary.at("agent").get<std::string>();
    run.seed = summary.at("seed").get<std::uint64_t>();
    run.status = summary.value("status", std::string("finished"));
    if (summary.contains("threshold") && !summary["threshold"].is_null()) {
      run.threshold = summary["threshold"].get<double>();
    }
    run.wall_seconds = summary.at("wall_seconds").get<double>();
    if (summary.contains("gate")) {
      run.gate = summary["gate"].is_null() ? std::string() : summary["gate"].get<std::string>();
    }
    if (summary.contains("gate_real_steps") && !summary["gate_real_steps"].is_null()) {
      run.gate_real_steps = summary["gate_real_steps"].get<double>();
    }
    if (summary.contains("updates") && !summary["updates"].is_null()) {
      run.updates = summary["updates"].get<double>();
    }
    if (summary.contains("model_parameters") && !summary["model_parameters"].is_null()) {
      run.model_parameters = summary["model_parameters"].get<double>();
    }
    if (summary.contains("hyperparameters") && !summary["hyperparameters"].is_null()) {
      run.hyperparameters = summary["hyperparameters"].get<std::string>();
      if (run.hyperparameters.empty()) run.hyperparameters = "default";
    }
  } catch (const json::exception& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
}

void ReadCurve(const fs::path& path, SweepRun& run) {
  if (!fs::exists(path)) {
    throw std::runtime_error(path.string() + ": missing (every run directory with a summary.json "
                                             "needs its learning_curve.csv)");
  }
  const sysid::Table table = sysid::ReadCsv(path);
  const char* const columns[5] = {"real_steps", "model_steps", "return_mean", "return_std",
                                  "wall_seconds"};
  long index[5];
  for (int c = 0; c < 5; ++c) {
    const auto it = std::find(table.names.begin(), table.names.end(), columns[c]);
    if (it == table.names.end()) {
      throw std::runtime_error(path.string() + ":" + std::to_string(table.header_line) +
                               ": no column '" + columns[c] + "'");
    }
    index[c] = it - table.names.begin();
  }
  run.curve.resize(static_cast<std::size_t>(table.values.rows()));
  for (long i = 0; i < table.values.rows(); ++i) {
    SweepPoint& p = run.curve[static_cast<std::size_t>(i)];
    p.real_steps = table.values(i, index[0]);
    p.model_steps = table.values(i, index[1]);
    p.return_mean = table.values(i, index[2]);
    p.return_std = table.values(i, index[3]);
    p.wall_seconds = table.values(i, index[4]);
  }
}

// A finished run's results against its threshold.
SweepRunResult Evaluate(const SweepRun& run) {
  SweepRunResult r;
  r.seed = run.seed;
  r.dir = run.dir;
  r.threshold = run.threshold ? run.threshold : DefaultThreshold(run.env);
  r.wall_seconds = run.wall_seconds;
  r.gate = run.gate;
  r.gate_real_steps = run.gate_real_steps;
  r.updates = run.updates;
  r.model_parameters = run.model_parameters;
  if (!run.curve.empty()) {
    r.final_return = run.curve.back().return_mean;
    r.real_steps = run.curve.back().real_steps;
  }
  if (!r.threshold) return r;
  std::vector<double> returns;
  for (const SweepPoint& point : run.curve) returns.push_back(point.return_mean);
  const ThresholdCrossings crossings = FindThresholdCrossings(returns, *r.threshold);
  if (crossings.first_crossing) {
    const std::size_t i = *crossings.first_crossing;
    r.threshold_point = i;
    r.real_steps_to_threshold = run.curve[i].real_steps;
    r.model_steps_to_threshold = run.curve[i].model_steps;
    r.wall_seconds_to_threshold = run.curve[i].wall_seconds;
  }
  if (crossings.stays_solved) {
    r.stay_solved_point = *crossings.stays_solved;
    r.real_steps_to_stay_solved = run.curve[*crossings.stays_solved].real_steps;
  }
  return r;
}

// The curve over the evaluation points every finished run has.
std::vector<SweepCurvePoint> MeanCurve(const std::vector<SweepRun>& runs) {
  std::size_t points = runs.empty() ? 0 : std::numeric_limits<std::size_t>::max();
  for (const SweepRun& run : runs) points = std::min(points, run.curve.size());
  std::vector<SweepCurvePoint> curve;
  for (std::size_t i = 0; i < points; ++i) {
    std::vector<double> real, model, ret, wall;
    for (const SweepRun& run : runs) {
      real.push_back(run.curve[i].real_steps);
      model.push_back(run.curve[i].model_steps);
      ret.push_back(run.curve[i].return_mean);
      wall.push_back(run.curve[i].wall_seconds);
    }
    SweepCurvePoint p;
    std::tie(p.return_mean, p.return_std) = MeanStd(ret);
    p.real_steps = MeanStd(real).first;
    p.model_steps = MeanStd(model).first;
    p.wall_seconds = MeanStd(wall).first;
    curve.push_back(p);
  }
  return curve;
}

// Sorts the finished runs by seed and computes the group's statistics.
void Finish(SweepGroup& group) {
  std::stable_sort(group.runs.begin(), group.runs.end(),
                   [](const SweepRun& a, const SweepRun& b) { return a.seed < b.seed; });
  std::vector<double> real_to, model_to, wall_to, wall, final_return, gate_steps, stay_to, updates,
      model_parameters;
  group.shortest_budget = kInfinity;
  group.results.clear();
  group.gates.clear();
  group.gate_not_recorded = 0;
  for (const SweepRun& run : group.runs) {
    SweepRunResult r = Evaluate(run);
    group.threshold = r.threshold;
    if (!r.gate) {
      if (run.agent != kSac && run.agent != kMbpo) ++group.gate_not_recorded;
    } else if (!r.gate->empty() &&
               std::find(group.gates.begin(), group.gates.end(), *r.gate) == group.gates.end()) {
      group.gates.push_back(*r.gate);
    }
    if (r.gate && !r.gate->empty() && r.gate_real_steps) gate_steps.push_back(*r.gate_real_steps);
    wall.push_back(r.wall_seconds);
    if (r.updates) updates.push_back(*r.updates);
    if (r.model_parameters && *r.model_parameters > 0)
      model_parameters.push_back(*r.model_parameters);
    if (r.final_return) final_return.push_back(*r.final_return);
    if (r.real_steps) group.shortest_budget = std::min(group.shortest_budget, *r.real_steps);
    if (r.threshold_point) {
      real_to.push_back(*r.real_steps_to_threshold);
      model_to.push_back(*r.model_steps_to_threshold);
      wall_to.push_back(*r.wall_seconds_to_threshold);
    }
    if (r.stay_solved_point) stay_to.push_back(*r.real_steps_to_stay_solved);
    group.results.push_back(std::move(r));
  }
  group.real_steps_to_threshold = Summarize(std::move(real_to));
  group.model_steps_to_threshold = Summarize(std::move(model_to));
  group.wall_seconds_to_threshold = Summarize(std::move(wall_to));
  group.real_steps_to_stay_solved = Summarize(std::move(stay_to));
  group.wall_seconds = Summarize(std::move(wall));
  group.updates = Summarize(std::move(updates));
  group.model_parameters = Summarize(std::move(model_parameters));
  group.final_return = Summarize(std::move(final_return));
  group.gate_real_steps = Summarize(std::move(gate_steps));
  group.curve = MeanCurve(group.runs);
}

// The statistics a metric compares.
const SweepStats& MetricSteps(const SweepGroup& group, SweepSpeedupMetric metric) {
  return metric == SweepSpeedupMetric::kThreshold ? group.real_steps_to_threshold
                                                  : group.real_steps_to_stay_solved;
}

// The ratio as the tables show it: "10", "> 60", "-".
std::string RatioText(const SweepSpeedup& s) {
  switch (s.kind) {
    case SweepSpeedup::Kind::kRatio:
      return Number(s.value);
    case SweepSpeedup::Kind::kLowerBound:
      return "> " + Number(s.value);
    default:
      return "-";
  }
}

// What qualifies the ratio, in the env's section; the words say what was reached: "reached the
// threshold", "reached it", "at the threshold" (first crossing) or "stayed solved" (twice) and
// "that stayed solved". The groups are named by their labels.
std::string RatioNote(const SweepSpeedup& s, const std::string& reached = "reached the threshold",
                      const std::string& reach = "reached it",
                      const std::string& seed_that = "at the threshold") {
  switch (s.kind) {
    case SweepSpeedup::Kind::kRatio:
      return s.partial ? " (over the seeds that " + reached + " only)" : "";
    case SweepSpeedup::Kind::kLowerBound: {
      std::string note = " (" + s.baseline + " " + reached + " in none of its " +
                         std::to_string(s.baseline_runs) + " runs of at least " +
                         Grouped(s.baseline_budget) + " real steps";
      if (s.partial) note += "; " + s.agent + " over the seeds that " + reach + " only";
      return note + ")";
    }
    case SweepSpeedup::Kind::kNoBaselineEvaluations:
      return " (the " + s.baseline + " runs have no evaluations)";
    default:
      return " (needs both agents with at least one seed " + seed_that + ")";
  }
}

// The stays-solved note's words.
std::string StayNote(const SweepSpeedup& s) {
  return RatioNote(s, "stayed solved", "stayed solved", "that stayed solved");
}

std::string WithTimes(const std::string& ratio) { return ratio + (ratio == "-" ? "" : "×"); }

// The overview's cell of real steps to threshold for one group, with its gate (if any) and its
// preset when not the default ("rl-zoo").
std::string StepsCell(const SweepEnv& env, const std::string& agent) {
  const auto it = env.agents.find(agent);
  if (it == env.agents.end() || it->second.runs.empty()) return "-";
  const SweepGroup& g = it->second;
  const std::string reached = std::to_string(g.reached()) + "/" + std::to_string(g.runs.size());
  const std::string gate = SweepGateText(g);
  std::string gate_note = gate.empty() ? "" : "; " + gate;
  if (g.hyperparameters != "default") gate_note += "; " + CellText(g.hyperparameters);
  if (g.reached() == 0) {
    return "not reached (" + reached + " in " + Grouped(g.shortest_budget) + " real steps" +
           gate_note + ")";
  }
  return StepsText(g.real_steps_to_threshold) + " (" + reached + gate_note + ")";
}

// The overview's cell of real steps to stay solved for one agent: "mean ± std (k/n)", "never
// (0/n)", "-" without runs.
std::string StaySolvedCell(const SweepEnv& env, const std::string& agent) {
  const auto it = env.agents.find(agent);
  if (it == env.agents.end() || it->second.runs.empty()) return "-";
  const SweepGroup& g = it->second;
  const std::string stayed =
      std::to_string(g.stayed_solved()) + "/" + std::to_string(g.runs.size());
  if (g.stayed_solved() == 0) return "never (" + stayed + ")";
  return StepsText(g.real_steps_to_stay_solved) + " (" + stayed + ")";
}

std::string WallCell(const SweepEnv& env, const std::string& agent) {
  const auto it = env.agents.find(agent);
  if (it == env.agents.end() || it->second.wall_seconds_to_threshold.count == 0) return "-";
  return Grouped(it->second.wall_seconds_to_threshold.mean);
}

std::string FinalCell(const SweepEnv& env, const std::string& agent) {
  const auto it = env.agents.find(agent);
  return it == env.agents.end() ? "-" : MeanStdText(it->second.final_return);
}

// The overview's compute of one group, means per finished run: "247 s, 18,900 updates", with
// "(k/n)" when only k of its n runs recorded their updates; the wall seconds alone when none
// did; "-" without finished runs.
std::string ComputeCell(const SweepEnv& env, const std::string& agent) {
  const auto it = env.agents.find(agent);
  if (it == env.agents.end() || it->second.runs.empty()) return "-";
  const SweepGroup& g = it->second;
  std::string cell = Grouped(g.wall_seconds.mean) + " s";
  if (g.updates.count > 0) cell += ", " + Grouped(g.updates.mean) + " updates";
  if (g.updates.count > 0 && g.updates.count < g.runs.size()) {
    cell += " (" + std::to_string(g.updates.count) + "/" + std::to_string(g.runs.size()) + ")";
  }
  return cell;
}

// dyna-sindy's real steps to threshold without its gate's (the paper has no gate; the gate's test
// rollouts come before training and train nothing, so a gate that took no real step, such as
// --gate free-run where it accepts the same model, gives the curve shifted left by them), over
// the runs that reached the threshold and recorded their gate's steps, with the ratios of the
// baseline's and mbpo's mean real steps to threshold to it: "20 ± 0 (170× / 143.8×)"; "-" when
// no such run took a gate step (nothing to remove), a ratio "-" when that agent has no run at
// the threshold.
std::string WithoutGateCell(const SweepEnv& env) {
  const auto dyna = env.agents.find(kDynaSindy);
  if (dyna == env.agents.end()) return "-";
  std::vector<double> steps;
  double gate_total = 0.0;
  for (const SweepRunResult& r : dyna->second.results) {
    if (!r.real_steps_to_threshold || !r.gate_real_steps) continue;
    steps.push_back(*r.real_steps_to_threshold - *r.gate_real_steps);
    gate_total += *r.gate_real_steps;
  }
  if (steps.empty() || gate_total == 0.0) return "-";
  const SweepStats without = Summarize(steps);
  // As the ratio columns: the baseline's mean real steps over these, or, when no baseline run
  // reached the threshold, its shortest budget over them, a lower bound ("> 200×").
  const auto ratio = [&](const std::string& agent, const SweepSpeedup& speedup) {
    const auto it = env.agents.find(agent);
    if (it == env.agents.end()) return std::string("-");
    if (it->second.real_steps_to_threshold.count > 0) {
      return Number(it->second.real_steps_to_threshold.mean / without.mean) + "×";
    }
    if (speedup.kind == SweepSpeedup::Kind::kLowerBound && std::isfinite(speedup.baseline_budget)) {
      return "> " + Number(speedup.baseline_budget / without.mean) + "×";
    }
    return std::string("-");
  };
  return StepsText(without) + " (" + ratio(env.baseline, env.speedup) + " / " +
         ratio(kMbpo, env.mbpo_speedup) + ")";
}

// A group's updates per run in its env's table: "mean ± std", with "(k/n)" when only k of its n
// finished runs recorded them; "-" when none did.
std::string UpdatesText(const SweepGroup& g) {
  if (g.updates.count == 0) return "-";
  std::string text = StepsText(g.updates);
  if (g.updates.count < g.runs.size()) {
    text += " (" + std::to_string(g.updates.count) + "/" + std::to_string(g.runs.size()) + ")";
  }
  return text;
}

json Nullable(double value) { return std::isfinite(value) ? json(value) : json(); }
template <typename T>
json Nullable(const std::optional<T>& value) {
  return value ? json(*value) : json();
}

json StatsJson(const SweepStats& s) {
  json values = json::array();
  for (const double v : s.values) values.push_back(Nullable(v));
  return {{"count", s.count},         {"mean", Nullable(s.mean)},     {"std", Nullable(s.std)},
          {"median", Nullable(s.median)}, {"q1", Nullable(s.q1)},     {"q3", Nullable(s.q3)},
          {"min", Nullable(s.min)},   {"max", Nullable(s.max)},       {"values", values}};
}

json GroupJson(const SweepGroup& g) {
  json not_finished = json::array();
  for (const SweepRun& run : g.not_finished) {
    not_finished.push_back({{"seed", run.seed}, {"status", run.status}, {"dir", run.dir.string()}});
  }
  json per_run = json::array();
  for (const SweepRunResult& r : g.results) {
    per_run.push_back({{"seed", r.seed},
                       {"dir", r.dir.string()},
                       {"threshold", Nullable(r.threshold)},
                       {"threshold_point", Nullable(r.threshold_point)},
                       {"real_steps_to_threshold", Nullable(r.real_steps_to_threshold)},
                       {"model_steps_to_threshold", Nullable(r.model_steps_to_threshold)},
                       {"wall_seconds_to_threshold", Nullable(r.wall_seconds_to_threshold)},
                       {"stay_solved_point", Nullable(r.stay_solved_point)},
                       {"real_steps_to_stay_solved", Nullable(r.real_steps_to_stay_solved)},
                       {"final_return", Nullable(r.final_return)},
                       {"real_steps", Nullable(r.real_steps)},
                       {"gate", r.gate ? (r.gate->empty() ? json() : json(*r.gate)) : json()},
                       {"gate_real_steps", Nullable(r.gate_real_steps)},
                       {"updates", Nullable(r.updates)},
                       {"model_parameters", Nullable(r.model_parameters)},
                       {"wall_seconds", r.wall_seconds}});
  }
  json curve = json::array();
  for (const SweepCurvePoint& p : g.curve) {
    curve.push_back({{"real_steps", p.real_steps},
                     {"model_steps", p.model_steps},
                     {"return_mean", Nullable(p.return_mean)},
                     {"return_std", Nullable(p.return_std)},
                     {"wall_seconds", p.wall_seconds}});
  }
  return {{"runs", g.runs.size()},
          {"agent", g.run_agent},
          {"hyperparameters", g.hyperparameters},
          {"updates", StatsJson(g.updates)},
          {"model_parameters", StatsJson(g.model_parameters)},
          {"gates", g.gates},
          {"gate_real_steps", StatsJson(g.gate_real_steps)},
          {"gate_not_recorded", g.gate_not_recorded},
          {"reached", g.reached()},
          {"stayed_solved", g.stayed_solved()},
          {"real_steps_to_stay_solved", StatsJson(g.real_steps_to_stay_solved)},
          {"not_reached", g.not_reached()},
          {"threshold", Nullable(g.threshold)},
          {"not_finished", not_finished},
          {"real_steps_to_threshold", StatsJson(g.real_steps_to_threshold)},
          {"model_steps_to_threshold", StatsJson(g.model_steps_to_threshold)},
          {"wall_seconds_to_threshold", StatsJson(g.wall_seconds_to_threshold)},
          {"wall_seconds", StatsJson(g.wall_seconds)},
          {"final_return", StatsJson(g.final_return)},
          {"shortest_budget", Nullable(g.shortest_budget)},
          {"per_run", per_run},
          {"curve", curve}};
}

// The kind's JSON name; kNoBaselineEvaluations names the baseline's agent:
// "no_sac_evaluations", "no_mbpo_evaluations".
std::string KindName(const SweepSpeedup& s) {
  switch (s.kind) {
    case SweepSpeedup::Kind::kRatio:
      return "ratio";
    case SweepSpeedup::Kind::kLowerBound:
      return "lower_bound";
    case SweepSpeedup::Kind::kNoBaselineEvaluations:
      return "no_" + s.baseline_agent + "_evaluations";
    default:
      return "undefined";
  }
}

// A speedup as JSON. `sac_keys`: also under the names from before the baseline was general,
// "sac_runs" and "sac_budget" (the speedups over a SAC group).
json SpeedupJson(const SweepSpeedup& s, bool sac_keys) {
  json j = {{"kind", KindName(s)},
            {"value", Nullable(s.value)},
            {"partial", s.partial},
            {"baseline", s.baseline},
            {"agent", s.agent},
            {"baseline_runs", s.baseline_runs},
            {"baseline_budget", Nullable(s.baseline_budget)}};
  if (sac_keys) {
    j["sac_runs"] = s.baseline_runs;
    j["sac_budget"] = Nullable(s.baseline_budget);
  }
  return j;
}

}  // namespace

SweepStats Summarize(std::vector<double> values) {
  SweepStats s;
  s.count = values.size();
  std::tie(s.mean, s.std) = MeanStd(values);
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  s.median = SortedQuantile(sorted, 0.5);
  s.q1 = SortedQuantile(sorted, 0.25);
  s.q3 = SortedQuantile(sorted, 0.75);
  s.min = sorted.empty() ? kNaN : sorted.front();
  s.max = sorted.empty() ? kNaN : sorted.back();
  s.values = std::move(values);
  return s;
}

double Quantile(std::vector<double> values, double p) {
  if (!(p >= 0.0 && p <= 1.0)) {
    throw std::invalid_argument("Quantile: p = " + Number(p) + " is outside [0, 1]");
  }
  std::sort(values.begin(), values.end());
  return SortedQuantile(values, p);
}

std::string SweepAgentLabel(const std::string& agent, const std::string& hyperparameters) {
  if (hyperparameters.empty() || hyperparameters == "default") return agent;
  return agent + " (" + hyperparameters + ")";
}

std::string SweepAgentLabel(const SweepRun& run) {
  return SweepAgentLabel(run.agent, run.hyperparameters);
}

SweepSpeedup SweepSpeedupOver(const SweepEnv& env, const std::string& baseline,
                              const std::string& agent, SweepSpeedupMetric metric) {
  SweepSpeedup s;
  s.baseline = baseline;
  s.agent = agent;
  const auto base = env.agents.find(baseline);
  const auto over = env.agents.find(agent);
  if (base == env.agents.end() || over == env.agents.end()) return s;
  const SweepGroup& b = base->second;
  const SweepGroup& a = over->second;
  s.baseline_agent = b.run_agent;
  const SweepStats& b_steps = MetricSteps(b, metric);
  const SweepStats& a_steps = MetricSteps(a, metric);
  s.baseline_runs = b.runs.size();
  s.baseline_budget = b.shortest_budget;
  if (b_steps.count > 0 && a_steps.count > 0) {
    s.kind = SweepSpeedup::Kind::kRatio;
    s.value = b_steps.mean / a_steps.mean;
    s.partial = b_steps.count < b.runs.size() || a_steps.count < a.runs.size();
  } else if (!b.runs.empty() && a_steps.count > 0) {
    // The baseline never got there: its budget bounds the speedup from below.
    if (std::isfinite(b.shortest_budget)) {
      s.kind = SweepSpeedup::Kind::kLowerBound;
      s.value = b.shortest_budget / a_steps.mean;
      s.partial = a_steps.count < a.runs.size();
    } else {
      s.kind = SweepSpeedup::Kind::kNoBaselineEvaluations;
    }
  }
  return s;
}

SweepRun ReadSweepRun(const fs::path& dir) {
  SweepRun run;
  run.dir = dir;
  const fs::path summary = dir / "summary.json";
  if (!fs::exists(summary)) {
    throw std::runtime_error(summary.string() + ": missing (not a sindy train run directory?)");
  }
  ReadSummary(summary, run);
  ReadCurve(dir / "learning_curve.csv", run);
  return run;
}

std::vector<fs::path> FindRunSummaries(const fs::path& dir) {
  std::vector<fs::path> summaries;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().filename() == "summary.json") {
      summaries.push_back(entry.path());
    }
  }
  std::sort(summaries.begin(), summaries.end());
  return summaries;
}

SweepAggregate AggregateRuns(std::vector<SweepRun> runs) {
  SweepAggregate aggregate;
  for (SweepRun& run : runs) {
    SweepEnv& env = aggregate.envs[run.env];
    const std::string label = SweepAgentLabel(run);
    SweepGroup& group = env.agents[label];
    group.env = run.env;
    group.agent = label;
    group.run_agent = run.agent;
    group.hyperparameters = run.hyperparameters.empty() ? "default" : run.hyperparameters;
    (run.status == "finished" ? group.runs : group.not_finished).push_back(std::move(run));
  }
  for (auto& [name, env] : aggregate.envs) {
    env.env = name;
    env.goal = Goal(name);
    env.paper_speedup = PaperSpeedup(name);
    env.paper_mbpo_speedup = PaperMbpoSpeedup(name);
    for (auto& [agent, group] : env.agents) {
      Finish(group);
      for (const SweepRunResult& r : group.results) {
        if (r.threshold) env.threshold = r.threshold;
      }
    }
    // The SAC baseline: the tuned group where it has finished runs.
    const auto tuned = env.agents.find(kTunedSac);
    env.baseline = tuned != env.agents.end() && !tuned->second.runs.empty() ? kTunedSac : kSac;
    env.speedup = SweepSpeedupOver(env, env.baseline, kDynaSindy, SweepSpeedupMetric::kThreshold);
    env.stay_solved_speedup =
        SweepSpeedupOver(env, env.baseline, kDynaSindy, SweepSpeedupMetric::kStaySolved);
    env.untuned_speedup.reset();
    if (env.baseline != kSac && env.agents.count(kSac) > 0) {
      env.untuned_speedup = SweepSpeedupOver(env, kSac, kDynaSindy, SweepSpeedupMetric::kThreshold);
    }
    env.mbpo_speedup = SweepSpeedupOver(env, kMbpo, kDynaSindy, SweepSpeedupMetric::kThreshold);
    env.mbpo_stay_solved_speedup =
        SweepSpeedupOver(env, kMbpo, kDynaSindy, SweepSpeedupMetric::kStaySolved);
  }
  return aggregate;
}

SweepAggregate AggregateSweep(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw std::invalid_argument(dir.string() + ": not a directory");
  const std::vector<fs::path> summaries = FindRunSummaries(dir);
  if (summaries.empty()) {
    throw std::invalid_argument(dir.string() + ": no summary.json below it (no finished sindy "
                                               "train runs)");
  }
  std::vector<SweepRun> runs;
  for (const fs::path& path : summaries) runs.push_back(ReadSweepRun(path.parent_path()));
  return AggregateRuns(std::move(runs));
}

std::string SweepCurveCsv(const SweepAggregate& aggregate) {
  std::ostringstream csv;
  csv << std::setprecision(std::numeric_limits<double>::max_digits10);
  csv << "env,agent,point,seeds,real_steps,model_steps,return_mean,return_std,wall_seconds\n";
  for (const auto& [name, env] : aggregate.envs) {
    for (const auto& [agent, group] : env.agents) {
      for (std::size_t i = 0; i < group.curve.size(); ++i) {
        const SweepCurvePoint& p = group.curve[i];
        csv << name << ',' << agent << ',' << i << ',' << group.runs.size() << ','
            << p.real_steps << ',' << p.model_steps << ',' << p.return_mean << ','
            << p.return_std << ',' << p.wall_seconds << '\n';
      }
    }
  }
  return csv.str();
}

std::string SweepCurveData(const SweepGroup& group) {
  std::ostringstream dat;
  dat << std::setprecision(std::numeric_limits<double>::max_digits10);
  for (const SweepCurvePoint& p : group.curve) {
    dat << p.real_steps << ' ' << p.real_steps + p.model_steps << ' ' << p.return_mean << ' '
        << p.return_std << '\n';
  }
  return dat.str();
}

std::string SweepCurveDataName(const SweepGroup& group) {
  return "curve-" + FileNamePart(group.env) + "-" + FileNamePart(group.agent) + ".dat";
}

std::string SweepPlotScript(const SweepEnv& env) {
  std::ostringstream gp;
  gp << "# gnuplot " << env.env << ".gp  (run in this directory)\n"
     << "set terminal pngcairo noenhanced size 1400,600\nset output "
     << GnuplotString(env.env + ".png") << "\n"
     << "set multiplot layout 1,2 title " << GnuplotString(env.env + ": mean +- std over seeds")
     << "\n"
     << "set key bottom right\nset grid\nset ylabel 'evaluation return'\n";
  for (int panel = 0; panel < 2; ++panel) {
    if (panel == 0) gp << "set logscale x\nset xlabel 'real-environment steps'\n";
    else gp << "unset logscale x\nset xlabel 'training steps (real + model)'\n";
    gp << "plot ";
    const char* separator = "";
    for (const auto& [agent, group] : env.agents) {
      if (group.runs.empty()) continue;
      gp << separator << GnuplotString(SweepCurveDataName(group)) << " using " << (panel + 1)
         << ":3:4 with yerrorlines title "
         << GnuplotString(agent + " (" + std::to_string(group.runs.size()) + " seeds)");
      separator = ", ";
    }
    if (env.threshold) gp << separator << Number(*env.threshold) << " title 'threshold' dt 2";
    gp << "\n";
  }
  gp << "unset multiplot\n";
  return gp.str();
}

std::string SweepGateText(const SweepGroup& group) {
  std::string text;
  if (!group.gates.empty()) {
    for (std::size_t i = 0; i < group.gates.size(); ++i) {
      text += (i > 0 ? " / " : "") + group.gates[i];
    }
    text += " gate";
    const SweepStats& steps = group.gate_real_steps;
    if (steps.count > 0 && steps.max == 0.0) {
      text += ", no real steps";
    } else if (steps.count > 0) {
      text += ", " + StepsText(steps) + " real steps";
    }
  }
  if (group.gate_not_recorded > 0) {
    if (!text.empty()) text += "; ";
    text += group.gate_not_recorded == group.runs.size()
                ? std::string("gate not recorded")
                : std::to_string(group.gate_not_recorded) + " run(s) with no gate recorded";
  }
  return text;
}

std::string SweepOverviewMarkdown(const SweepAggregate& aggregate) {
  std::ostringstream overview;
  overview << "\n## Dyna-SINDy against SAC and MBPO\n\n"
           << "| env (goal for dyna-sindy) | dyna-sindy: real steps to threshold (the gate's "
              "included; which gate) | sac: real steps to threshold (its preset when tuned) | "
              "ratio | paper | sac with this project's defaults, where the column before is "
              "tuned: real steps to threshold (ratio) | mbpo: real steps to threshold | ratio vs "
              "mbpo | paper vs mbpo | "
              "real steps to stay solved, dyna-sindy / sac (ratio) | wall s to threshold, "
              "dyna-sindy / sac | final return, dyna-sindy / sac | without the gate's real "
              "steps: dyna-sindy (ratio vs sac / mbpo) | wall s and updates per run, "
              "dyna-sindy / sac / mbpo |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [name, env] : aggregate.envs) {
    const std::string& sac = env.baseline;
    const auto mbpo = env.agents.find(kMbpo);
    const bool mbpo_ran = mbpo != env.agents.end() && !mbpo->second.runs.empty();
    overview << "| " << name << (env.goal.empty() ? "" : " (" + env.goal + ")") << " | "
             << StepsCell(env, kDynaSindy) << " | " << StepsCell(env, sac) << " | "
             << WithTimes(RatioText(env.speedup)) << " | " << env.paper_speedup << " | "
             << (env.untuned_speedup ? StepsCell(env, kSac) + " (" +
                                           WithTimes(RatioText(*env.untuned_speedup)) + ")"
                                     : std::string("-"))
             << " | " << StepsCell(env, kMbpo) << " | " << WithTimes(RatioText(env.mbpo_speedup)) << " | "
             << (mbpo_ran ? env.paper_mbpo_speedup : "-") << " | "
             << StaySolvedCell(env, kDynaSindy) << " / " << StaySolvedCell(env, sac) << " ("
             << WithTimes(RatioText(env.stay_solved_speedup)) << ") | " << WallCell(env, kDynaSindy)
             << " / " << WallCell(env, sac) << " | " << FinalCell(env, kDynaSindy) << " / "
             << FinalCell(env, sac) << " | " << WithoutGateCell(env) << " | "
             << ComputeCell(env, kDynaSindy) << " / "
             << ComputeCell(env, sac) << " / " << ComputeCell(env, kMbpo) << " |\n";
  }
  return overview.str();
}

std::string SweepEnvMarkdown(const SweepEnv& env, bool plotted) {
  std::ostringstream md;
  md << "\n## " << env.env;
  if (env.threshold) md << " (threshold " << Number(*env.threshold) << ")";
  md << "\n\n| agent | runs | reached | gate | real steps to threshold (the gate's included) | "
        "model steps to threshold | wall s to threshold | real steps to stay solved | wall s "
        "per run | updates per run | final return |\n"
     << "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [agent, group] : env.agents) {
    const std::string gate = SweepGateText(group);
    md << "| " << CellText(agent) << " | " << group.runs.size();
    if (!group.not_finished.empty()) md << " (+" << group.not_finished.size() << " not finished)";
    md << " | " << group.reached() << "/" << group.runs.size() << " | "
       << (gate.empty() ? "-" : gate) << " | " << StepsText(group.real_steps_to_threshold) << " | "
       << StepsText(group.model_steps_to_threshold) << " | "
       << MeanStdText(group.wall_seconds_to_threshold) << " | "
       << StepsText(group.real_steps_to_stay_solved) << " (" << group.stayed_solved() << "/"
       << group.runs.size() << ") | " << MeanStdText(group.wall_seconds) << " | "
       << UpdatesText(group) << " | " << MeanStdText(group.final_return) << " |\n";
  }
  bool listed = false;
  for (const auto& [agent, group] : env.agents) {
    for (const SweepRun& run : group.not_finished) {
      md << "\n" << agent << " seed " << run.seed << ": status " << run.status << " ("
         << run.dir.string() << ")";
      listed = true;
    }
  }
  // The size of the learned network models (mbpo's ensemble), a paragraph of its own.
  const char* paragraph = listed ? "\n\n" : "\n";
  for (const auto& [agent, group] : env.agents) {
    const SweepStats& parameters = group.model_parameters;
    if (parameters.count == 0) continue;
    md << paragraph << agent << ": "
       << (parameters.min == parameters.max
               ? "model of " + Grouped(parameters.min)
               : "models of " + Grouped(parameters.min) + "–" + Grouped(parameters.max))
       << " parameters";
    paragraph = "\n";
  }
  md << "\n\nSpeedup in real steps to threshold (" << env.baseline << " / " << kDynaSindy
     << "): " << WithTimes(RatioText(env.speedup)) << RatioNote(env.speedup);
  const auto dyna = env.agents.find(kDynaSindy);
  if (env.speedup.kind != SweepSpeedup::Kind::kUndefined && dyna != env.agents.end()) {
    const SweepGroup& d = dyna->second;
    if (!d.gates.empty()) {
      SweepGroup recorded = d;  // the gate's words without the unrecorded runs
      recorded.gate_not_recorded = 0;
      md << "; dyna-sindy's real steps include its gate's (" << SweepGateText(recorded) << ")";
    }
    if (d.gate_not_recorded > 0) {
      md << "; " << d.gate_not_recorded << " dyna-sindy run(s) recorded no gate (older "
         << "binaries): a gate's real steps are not in their counts";
    }
  }
  md << "; the paper's: " << env.paper_speedup << "\n";
  if (env.untuned_speedup) {
    md << "\nSpeedup in real steps to threshold against the untuned " << kSac << " (" << kSac
       << " / " << kDynaSindy << "): " << WithTimes(RatioText(*env.untuned_speedup))
       << RatioNote(*env.untuned_speedup) << "\n";
  }
  md << "\nSpeedup in real steps to stay solved (" << env.baseline << " / " << kDynaSindy
     << "): " << WithTimes(RatioText(env.stay_solved_speedup)) << StayNote(env.stay_solved_speedup)
     << "\n";
  if (env.agents.count(kMbpo) > 0) {
    md << "\nSpeedup over mbpo in real steps to threshold (" << kMbpo << " / " << kDynaSindy
       << "): " << WithTimes(RatioText(env.mbpo_speedup)) << RatioNote(env.mbpo_speedup)
       << "; the paper's: " << env.paper_mbpo_speedup << "\n"
       << "\nSpeedup over mbpo in real steps to stay solved (" << kMbpo << " / " << kDynaSindy
       << "): " << WithTimes(RatioText(env.mbpo_stay_solved_speedup))
       << StayNote(env.mbpo_stay_solved_speedup) << "\n";
  }
  if (plotted) md << "\n![" << env.env << "](" << env.env << ".png)\n";
  return md.str();
}

std::string SweepSummaryMarkdown(const SweepAggregate& aggregate,
                                 const std::set<std::string>& plotted) {
  std::string text =
      "# Sweep summary\n\n"
      "Real steps to threshold: the real-environment steps (SINDy data, fine-tuning episodes "
      "and the steps the gate took to check the model included; the gate is named) at the first "
      "evaluation whose mean return (deterministic policy) reaches the threshold; mean ± "
      "population std over the seeds that reached it (reached: how many of the finished "
      "runs). Model steps and wall seconds are taken at the same evaluation. Real steps to stay "
      "solved: at the first evaluation after which the mean return never drops below the "
      "threshold again (none when the last evaluation is below it); over the seeds that stay "
      "solved (k/n). Final return: the last evaluation, mean ± std over seeds. Updates: the "
      "agent's gradient updates per run, over the runs that recorded them. Runs trained with a "
      "hyperparameter preset other than the default form a group of their own, labelled with "
      "it (\"sac (rl-zoo)\"); dyna-sindy's ratio against SAC uses the tuned sac (rl-zoo) where "
      "an env has it, and the untuned sac's is given next to it.\n";
  text += SweepOverviewMarkdown(aggregate);
  for (const auto& [name, env] : aggregate.envs) {
    text += SweepEnvMarkdown(env, plotted.count(name) > 0);
  }
  return text;
}

std::string SweepAggregateJson(const SweepAggregate& aggregate) {
  json envs = json::object();
  for (const auto& [name, env] : aggregate.envs) {
    json agents = json::object();
    for (const auto& [agent, group] : env.agents) agents[agent] = GroupJson(group);
    envs[name] = {
        {"threshold", Nullable(env.threshold)},
        {"goal", env.goal},
        {"paper_speedup", env.paper_speedup},
        {"paper_mbpo_speedup", env.paper_mbpo_speedup},
        {"baseline", env.baseline},
        {"speedup", SpeedupJson(env.speedup, true)},
        {"stay_solved_speedup", SpeedupJson(env.stay_solved_speedup, true)},
        {"untuned_speedup", env.untuned_speedup ? SpeedupJson(*env.untuned_speedup, true) : json()},
        {"mbpo_speedup", SpeedupJson(env.mbpo_speedup, false)},
        {"mbpo_stay_solved_speedup", SpeedupJson(env.mbpo_stay_solved_speedup, false)},
        {"agents", agents}};
  }
  return json{{"envs", envs}}.dump(2) + "\n";
}

std::string WriteSweepAggregate(const SweepAggregate& aggregate, const fs::path& dir) {
  std::set<std::string> plotted;
  for (const auto& [name, env] : aggregate.envs) {
    for (const auto& [agent, group] : env.agents) {
      sysid::WriteFileAtomically(dir / SweepCurveDataName(group), SweepCurveData(group));
    }
    sysid::WriteFileAtomically(dir / (name + ".gp"), SweepPlotScript(env));
    if (sysid::RunGnuplot(dir, name + ".gp", name + ".png")) plotted.insert(name);
  }
  sysid::WriteFileAtomically(dir / "aggregate.csv", SweepCurveCsv(aggregate));
  const std::string text = SweepSummaryMarkdown(aggregate, plotted);
  sysid::WriteFileAtomically(dir / "summary.md", text);
  return text;
}

}  // namespace rl
