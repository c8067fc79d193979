// sindy diagnose MODEL.json DATA.csv [--json] [--report DIR] [--time NAME] [--episode NAME]
//   [--derivative SPEC] [--bins B] [--max-lag L] [--max-delay D] [--term EXPR]... [--criterion
//   bic|aicc] [--top N] [--refit-output PATH] [--residual derivative|one-step] [--hold zoh|linear]:
//   where the model fails (binned residuals, whiteness) and which physical effect is missing (the
//   catalogue ranked by error reduction ratio, confirmed on held-out rows), with the `sindy fit`
//   command that adds the winner.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "cli_common.hpp"
#include "sysid/files.hpp"
#include "sysid/csv.hpp"
#include "sysid/fit.hpp"
#include "sysid/model.hpp"
#include "validation/effects.hpp"
#include "validation/prediction.hpp"
#include "validation/residuals.hpp"

namespace app {

namespace {

namespace fs = std::filesystem;

struct DiagnoseArgs {
  std::string model;
  std::string data;
  bool json = false;
  std::string report;
  std::string time;
  std::string episode;
  std::string derivative = "fd";
  int bins = 5;
  int max_lag = 25;
  int max_delay = 5;
  std::vector<std::string> terms;
  std::string criterion = "bic";
  int top = 3;
  std::string refit_output;
  std::string residual = "auto";
  std::string hold = "zoh";
};


std::string Short(double value, int digits = 3) {
  if (!std::isfinite(value)) return "-";
  std::ostringstream out;
  out << std::setprecision(digits) << value;
  return out.str();
}

// The output path of the refit: MODEL's stem + "_" + family + its extension, beside MODEL.
std::string DefaultRefitOutput(const std::string& model_path, const std::string& family) {
  const fs::path path(model_path);
  return (path.parent_path() / (path.stem().string() + "_" + family + path.extension().string()))
      .string();
}

// The model's own fit command with `term` added and the output replaced, starting with this
// program as the user invoked it; nullopt when the file does not record it. The arguments come
// from provenance.argv (exact), else from provenance.command split as a shell would (files
// written before argv was recorded joined argv by spaces: right unless an argument had a blank).
std::optional<std::string> RefitCommand(const sysid::SparseModel& model, const std::string& term,
                                        const std::string& output) {
  const nlohmann::json meta = nlohmann::json::parse(model.metadata_json(), nullptr, false);
  if (meta.is_discarded() || !meta.contains("provenance") || !meta["provenance"].is_object()) {
    return std::nullopt;
  }
  const nlohmann::json& provenance = meta["provenance"];
  std::vector<std::string> tokens;
  if (provenance.contains("argv") && provenance["argv"].is_array()) {
    for (const nlohmann::json& word : provenance["argv"]) {
      if (!word.is_string()) return std::nullopt;
      tokens.push_back(word.get<std::string>());
    }
  } else if (provenance.contains("command") && provenance["command"].is_string()) {
    tokens = SplitShellWords(provenance["command"].get<std::string>());
  }
  if (tokens.size() < 2 || tokens[1] != "fit") return std::nullopt;
  std::ostringstream out;
  out << ProgramName();
  bool has_output = false;
  for (std::size_t k = 1; k < tokens.size(); ++k) {
    const std::string& t = tokens[k];
    if ((t == "-o" || t == "--output") && k + 1 < tokens.size()) {
      out << ' ' << t << ' ' << ShellWord(output);
      has_output = true;
      ++k;
    } else if (t.rfind("--output=", 0) == 0) {
      out << " --output=" << ShellWord(output);
      has_output = true;
    } else if (t.rfind("-o", 0) == 0 && t.size() > 2 && t[2] != '-') {
      out << " -o " << ShellWord(output);
      has_output = true;
    } else {
      out << ' ' << ShellWord(t);
    }
  }
  out << " --term " << ShellQuote(term);
  if (!has_output) out << " -o " << ShellWord(output);
  return out.str();
}

sysid::Trajectory ReadData(const DiagnoseArgs& args, const sysid::SparseModel& model) {
  sysid::TrajectoryColumns layout;
  layout.state = model.state_names();
  layout.control = model.control_names();
  layout.time = TimeColumnFor(args.time, model.metadata_json());
  if (!args.episode.empty()) layout.episode = args.episode;
  layout.Validate();
  sysid::Table table = sysid::ReadCsv(args.data);
  ApplyModelDerivations(table, model.metadata_json(), layout);
  return sysid::MakeTrajectory(table, layout);
}

nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json();
}

nlohmann::json BinsJson(const validation::BinnedResidual& binned) {
  nlohmann::json bins = nlohmann::json::array();
  for (const validation::ResidualBin& b : binned.bins) {
    bins.push_back({{"lower", Number(b.lower)},
                    {"upper", Number(b.upper)},
                    {"count", b.count},
                    {"bias", Number(b.bias)},
                    {"rms", Number(b.rms)}});
  }
  return {{"bins", bins},
          {"rms_ratio", Number(binned.rms_ratio)},
          {"bias_changes_sign", binned.bias_changes_sign}};
}

nlohmann::json CorrelogramJson(const validation::Correlogram& c) {
  nlohmann::json values = nlohmann::json::array();
  for (double v : c.values) values.push_back(Number(v));
  return {{"lags", c.lags},
          {"values", values},
          {"bound", c.bound},
          {"significant_lags", c.significant_lags}};
}

// The report directory: report.md, residuals.csv (the winner's variable, the residual before and
// after), a gnuplot script and, with gnuplot on PATH, its PNG. Staged, then renamed into place.
std::string WriteReportDir(const DiagnoseArgs& args, const sysid::SparseModel& model,
                           const validation::ModelResiduals& residuals,
                           const std::vector<validation::EquationResiduals>& analysis,
                           const validation::EffectRanking& ranking, const std::string& summary,
                           const std::optional<std::string>& command) {
  sysid::ReportDirectory report(args.report, "diagnose");
  const fs::path& staging = report.staging();
  std::ostringstream md;
  md << "# Diagnosis of " << args.model << " on " << args.data << "\n\n```\n" << summary << "```\n";
  bool plots = false;
  if (const auto w = ranking.winner()) {
    const validation::EffectCandidate& c = ranking.candidates[*w];
    const Eigen::VectorXd after = validation::ResidualAfter(model, residuals, c);
    const Eigen::VectorXd before = residuals.residual.col(c.state_index);
    // The variable that explains it: the family's variable, else the equation's state.
    std::string variable = c.variable;
    if (std::find(residuals.variables.begin(), residuals.variables.end(), variable) ==
        residuals.variables.end()) {
      variable = c.state;
    }
    const long column =
        std::find(residuals.variables.begin(), residuals.variables.end(), variable) -
        residuals.variables.begin();
    std::ostringstream csv;
    csv << "time,episode," << variable << ",residual_before,residual_after\n";
    for (long k = 0; k < residuals.num_rows(); ++k) {
      csv << sysid::FormatDouble(residuals.time[k]) << ','
          << sysid::FormatDouble(residuals.episode_ids[residuals.episode[k]]) << ','
          << sysid::FormatDouble(residuals.inputs(k, column)) << ','
          << sysid::FormatDouble(before[k]) << ',' << sysid::FormatDouble(after[k]) << '\n';
    }
    sysid::WriteFileAtomically(staging / "residuals.csv", csv.str());
    std::ostringstream gp;
    gp << "set terminal pngcairo size 900,500 noenhanced\nset output 'residual.png'\nset datafile "
          "separator "
          "','\nset key autotitle columnhead\nset xlabel '"
       << variable << "'\nset ylabel 'residual of the " << c.state
       << " equation'\nplot 'residuals.csv' using 3:4 with dots title 'before', '' using 3:5 "
          "with dots title 'after adding "
       << c.term << "'\n";
    sysid::WriteFileAtomically(staging / "residual.gp", gp.str());
    if (std::system("command -v gnuplot >/dev/null 2>&1") == 0) {
      const std::string run =
          "cd " + ShellQuote(staging.string()) + " && gnuplot residual.gp >/dev/null 2>&1";
      plots = std::system(run.c_str()) == 0 && fs::exists(staging / "residual.png");
    }
    md << "\n## Residual of the " << c.state << " equation against " << variable
       << ", before and after adding `" << c.term << "`\n\n";
    if (plots) {
      md << "![residual](residual.png)\n";
    } else {
      md << "(gnuplot was not available: plot with `gnuplot residual.gp`; data in "
            "residuals.csv)\n";
    }
    if (command) md << "\nRefit:\n\n```\n" << *command << "\n```\n";
  }
  md << "\n## Residual bins\n";
  for (const validation::EquationResiduals& eq : analysis) {
    md << "\n### " << eq.state << " equation (RMS " << Short(eq.rms) << ")\n\n"
       << "| variable | bin | count | bias | RMS |\n|---|---|---|---|---|\n";
    for (const validation::BinnedResidual& b : eq.by_variable) {
      for (const validation::ResidualBin& bin : b.bins) {
        md << "| " << b.variable << " | [" << Short(bin.lower) << ", " << Short(bin.upper) << "] | "
           << bin.count << " | " << Short(bin.bias) << " | " << Short(bin.rms) << " |\n";
      }
    }
  }
  sysid::WriteFileAtomically(staging / "report.md", md.str());
  report.Commit();  // replaces only the files of an earlier report of ours
  return "report written to " + args.report + (plots ? " (plot included)" : "");
}

void RunDiagnose(const DiagnoseArgs& args) {
  validation::ResidualOptions residual_options;
  residual_options.num_bins = args.bins;
  residual_options.max_lag = args.max_lag;
  validation::EffectOptions effect_options;
  effect_options.max_delay = args.max_delay;
  effect_options.user_terms = args.terms;
  if (args.criterion == "bic") {
    effect_options.criterion = validation::InformationCriterion::kBic;
  } else if (args.criterion == "aicc") {
    effect_options.criterion = validation::InformationCriterion::kAicc;
  } else {
    throw UsageError("--criterion '" + args.criterion + "': expected bic or aicc");
  }
  if (args.top < 1) throw UsageError("--top " + std::to_string(args.top) + ": must be >= 1");
  sysid::DerivativeOptions derivative;
  try {
    residual_options.Validate();
    effect_options.Validate();
    derivative = sysid::ParseDerivativeSpec(args.derivative);
    derivative.Validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--bins/--max-lag/--max-delay/--derivative: ") + e.what());
  }
  for (const std::string& term : args.terms) {
    try {
      sysid::Expression::Parse(term);
    } catch (const std::invalid_argument& e) {
      throw UsageError("--term: " + std::string(e.what()));
    }
  }

  const sysid::SparseModel model = sysid::SparseModel::Load(args.model);
  const bool continuous = model.time() == sysid::TimeKind::kContinuous;
  const bool recorded = validation::RecordedDerivative(model).has_value();
  if (recorded) derivative = *validation::RecordedDerivative(model);
  const sysid::Trajectory data = ReadData(args, model);
  sysid::CheckSamplingMatches(model, data);  // a discrete model at another interval
  // Each --term must be finite on the data, as `fit --term` requires: a term that cannot be
  // evaluated (log of a negative value) is refused, not scored as "not significant".
  if (!args.terms.empty()) {
    std::vector<std::string> variables = model.state_names();
    variables.insert(variables.end(), model.control_names().begin(), model.control_names().end());
    Eigen::MatrixXd inputs(data.num_samples(), static_cast<Eigen::Index>(variables.size()));
    inputs << data.StackedStates(), data.StackedControls();
    for (const std::string& term : args.terms) {
      Eigen::MatrixXd values;
      try {
        values = sysid::EvaluateLibrary(sysid::Library::FromStrings({term}), variables, inputs);
      } catch (const std::invalid_argument& e) {
        throw UsageError("--term '" + term + "': " + e.what());
      }
      for (Eigen::Index i = 0; i < values.rows(); ++i) {
        if (std::isfinite(values(i, 0))) continue;
        long row = i;
        std::string where = args.data;
        for (const sysid::Episode& e : data.episodes) {
          if (row < e.num_samples()) {
            where += row < static_cast<long>(e.lines.size())
                         ? ":" + std::to_string(e.lines[row])
                         : " (episode " + sysid::FormatDouble(e.id) + ", sample " +
                               std::to_string(row + 1) + ")";
            break;
          }
          row -= e.num_samples();
        }
        throw UsageError(where + ": --term '" + term + "' is " +
                         sysid::FormatDouble(values(i, 0)) +
                         " on this row; every term must be finite on the data");
      }
    }
  }
  validation::PredictionOptions prediction;
  if (args.hold == "zoh") {
    prediction.control_hold = integrators::ControlHold::kZeroOrder;
  } else if (args.hold == "linear") {
    prediction.control_hold = integrators::ControlHold::kLinear;
  } else {
    throw UsageError("--hold '" + args.hold + "': expected zoh or linear");
  }
  if (args.residual != "auto" && args.residual != "derivative" && args.residual != "one-step") {
    throw UsageError("--residual '" + args.residual + "': expected auto, derivative or one-step");
  }
  // The report directory is refused (if it is not ours) before the work, nothing written.
  if (!args.report.empty()) sysid::ReportDirectory::Check(args.report);
  // auto (continuous models): both residuals, and the one in which the model's error is smaller
  // (Σ_i RMS r_i / RMS dx_i/dt). Noisy data favour the smoothing differentiator; fast sampling of
  // a band-limited input, whose derivative targets are biased, favours the one-step residual.
  validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, data, derivative);
  bool one_step = false;
  std::string residual_choice;
  if (continuous && args.residual != "derivative") {
    validation::ModelResiduals step = validation::ComputeOneStepResiduals(model, data, prediction);
    auto relative = [&residuals](const validation::ModelResiduals& r) {
      double sum = 0.0;
      for (long i = 0; i < r.residual.cols(); ++i) {
        const double scale =
            residuals.targets.col(i).norm() / std::sqrt(static_cast<double>(residuals.num_rows()));
        const double rms = r.residual.col(i).norm() / std::sqrt(static_cast<double>(r.num_rows()));
        sum += scale > 0.0 ? rms / scale : 0.0;
      }
      return sum;
    };
    const double derivative_error = relative(residuals), step_error = relative(step);
    one_step = args.residual == "one-step" || step_error < derivative_error;
    if (args.residual == "auto") {
      residual_choice = "(auto: relative RMS residual " + Short(derivative_error) +
                        " with the derivative targets, " + Short(step_error) + " one-step)";
    }
    if (one_step) residuals = std::move(step);
  }
  const std::vector<validation::EquationResiduals> analysis =
      validation::AnalyseResiduals(residuals, residual_options);
  validation::EffectRanking ranking;
  try {
    ranking = validation::RankEffects(model, residuals, effect_options);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());  // a --term naming an unknown variable, or too few rows
  }

  // The winner's refit command: the best significant candidate that is a term (a delay is not a
  // term of the library; it needs a shifted column).
  std::optional<std::size_t> term_winner;
  for (std::size_t j = 0; j < ranking.candidates.size(); ++j) {
    const validation::EffectCandidate& c = ranking.candidates[j];
    if (!c.significant) break;
    if (c.family != validation::EffectFamily::kDelay) {
      term_winner = j;
      break;
    }
  }
  std::optional<std::string> command;
  std::string refit_output;
  if (term_winner) {
    const validation::EffectCandidate& c = ranking.candidates[*term_winner];
    refit_output = args.refit_output.empty()
                       ? DefaultRefitOutput(args.model, validation::ToString(c.family))
                       : args.refit_output;
    command = RefitCommand(model, c.term, refit_output);
  }

  // The text report.
  std::ostringstream text;
  text << "Diagnosis of " << args.model << " on " << args.data << ": " << residuals.num_rows()
       << " regression rows in " << data.episodes.size() << " episode(s); residual of "
       << (one_step
               ? "one-step prediction (x[k+1] - predicted x[k+1])/h, " +
                     std::string(integrators::ToString(prediction.control_hold)) + " control hold"
           : continuous ? "dx/dt (derivative " + sysid::ToString(derivative) +
                              (recorded ? ", as in the fit)" : ", not recorded in the model)")
                        : std::string("x[k+1]"))
       << (residual_choice.empty() ? "" : " " + residual_choice) << "\n\nWhere it fails\n";
  for (const validation::EquationResiduals& eq : analysis) {
    text << "  " << eq.state << " equation: RMS residual " << Short(eq.rms) << " (target RMS "
         << Short(eq.target_rms) << ")\n";
    if (eq.findings.empty()) text << "    no bin stands out; the residual is white\n";
    for (const std::string& f : eq.findings) text << "    - " << f << '\n';
  }
  text << "\nWhich effect is missing (ERR: share of the equation's remaining residual explained; "
       << validation::ToString(ranking.criterion) << " change on " << ranking.held_out_rows
       << " held-out rows)\n";
  for (int i = 0; i < model.state_dim(); ++i) {
    const std::string& state = model.state_names()[i];
    text << "  " << state << " equation:\n";
    int shown = 0;
    for (const validation::EffectCandidate& c : ranking.candidates) {
      if (c.state != state || shown >= args.top) continue;
      ++shown;
      text << "    " << shown << ". " << c.label << ": + " << Short(c.coefficient, 6) << " * "
           << c.term << "; ERR " << Short(c.err) << "; held-out RMS " << Short(c.error_before)
           << " -> " << Short(c.error_after) << "; d" << validation::ToString(ranking.criterion)
           << ' ' << Short(c.criterion_change, 4)
           << (c.significant ? "; significant" : "; not significant") << '\n';
    }
  }
  if (!ranking.winner()) {
    text << "\nNo effect in the catalogue is significant: none lowers the held-out "
         << validation::ToString(ranking.criterion) << " by more than "
         << Short(effect_options.min_criterion_drop) << " and the held-out error by at least "
         << Short(100.0 * effect_options.min_improvement) << "%.\n";
  } else {
    const validation::EffectCandidate& w = ranking.candidates[*ranking.winner()];
    text << "\nMost likely missing: " << w.label << " in the " << w.state << " equation (" << w.term
         << ", coefficient " << Short(w.coefficient, 6) << ")\n";
    if (w.family == validation::EffectFamily::kDelay) {
      text << "A delay is not a library term: add a column holding " << w.variable << " shifted "
           << w.lag << " sample(s) later (" << w.term << ") and fit with it as the control.\n";
    }
    if (command) {
      text << "Refit with it:\n  " << *command << "\nthen check the error falls:\n  " << ProgramName() << " compare "
           << ShellWord(refit_output) << ' ' << ShellWord(args.data) << " --baseline "
           << ShellWord(args.model) << '\n';
    } else if (term_winner) {
      text << "The model file records no `sindy fit` command: add --term "
           << ShellQuote(ranking.candidates[*term_winner].term)
           << " to the command that made it.\n";
    }
  }

  std::string report_note;
  if (!args.report.empty()) {
    report_note = WriteReportDir(args, model, residuals, analysis, ranking, text.str(), command);
  }

  if (args.json) {
    nlohmann::json effects = nlohmann::json::array();
    for (const validation::EffectCandidate& c : ranking.candidates) {
      nlohmann::json e = {{"state", c.state},
                          {"effect", validation::ToString(c.family)},
                          {"label", c.label},
                          {"term", c.term},
                          {"variable", c.variable},
                          {"coefficient", Number(c.coefficient)},
                          {"significant", c.significant},
                          {"err", Number(c.err)},
                          {"error_before", Number(c.error_before)},
                          {"error_after", Number(c.error_after)},
                          {"criterion_change", Number(c.criterion_change)}};
      if (c.family == validation::EffectFamily::kDelay) e["lag"] = c.lag;
      effects.push_back(e);
    }
    nlohmann::json equations = nlohmann::json::object();
    for (const validation::EquationResiduals& eq : analysis) {
      nlohmann::json by_variable = nlohmann::json::object();
      for (const validation::BinnedResidual& b : eq.by_variable)
        by_variable[b.variable] = BinsJson(b);
      nlohmann::json cross = nlohmann::json::object();
      for (const validation::Correlogram& c : eq.cross_correlation)
        cross[c.with] = CorrelogramJson(c);
      equations[eq.state] = {{"rms", Number(eq.rms)},
                             {"target_rms", Number(eq.target_rms)},
                             {"by_variable", by_variable},
                             {"by_time", BinsJson(eq.by_time)},
                             {"by_episode", BinsJson(eq.by_episode)},
                             {"autocorrelation", CorrelogramJson(eq.autocorrelation)},
                             {"cross_correlation", cross},
                             {"findings", eq.findings}};
    }
    nlohmann::json doc = {
        {"model", args.model},
        {"data", args.data},
        {"criterion", validation::ToString(ranking.criterion)},
        {"training_rows", ranking.training_rows},
        {"held_out_rows", ranking.held_out_rows},
        {"effects", effects},
        {"residuals", equations},
        {"significant", ranking.winner().has_value()},
        {"residual", one_step ? "one-step" : (continuous ? "derivative" : "discrete")},
        {"fit_command", command ? nlohmann::json(*command) : nlohmann::json()},
        {"refit_output", command ? nlohmann::json(refit_output) : nlohmann::json()}};
    std::cout << doc.dump(2) << '\n';
    if (!report_note.empty()) std::cerr << report_note << '\n';
  } else {
    std::cout << text.str();
    if (!report_note.empty()) std::cout << report_note << '\n';
  }
}

}  // namespace

void AddDiagnoseCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{65, &AddDiagnoseCommand};
}  // namespace

void AddDiagnoseCommand(CLI::App& app) {
  auto args = std::make_shared<DiagnoseArgs>();
  CLI::App* cmd = app.add_subcommand(
      "diagnose", "Where a model fails against measurements, and which physical effect is missing");
  cmd->add_option("MODEL", args->model, "Model file (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("DATA", args->data, "CSV with the model's state and control columns")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_flag("--json", args->json, "Print one JSON object instead of the report");
  cmd->add_option("--report", args->report,
                  "Write report.md, residuals.csv and a residual plot into this directory");
  cmd->add_option("--time", args->time,
                  "Time column (default: the model's provenance.time_column, else t)");
  cmd->add_option("--episode", args->episode, "Episode column");
  cmd->add_option("--derivative", args->derivative,
                  "dx/dt method when the model file records none: fd, fd4, savgol:W:O")
      ->capture_default_str();
  cmd->add_option("--bins", args->bins, "Quantile bins per variable")->capture_default_str();
  cmd->add_option("--max-lag", args->max_lag, "Correlogram lags -L..L [samples]")
      ->capture_default_str();
  cmd->add_option("--max-delay", args->max_delay, "Input delays tried, 1..D samples")
      ->capture_default_str();
  cmd->add_option("--term", args->terms, "An extra candidate term of your own, repeatable");
  cmd->add_option("--criterion", args->criterion, "Information criterion: bic or aicc")
      ->capture_default_str();
  cmd->add_option("--top", args->top, "Candidates shown per equation")->capture_default_str();
  cmd->add_option("--refit-output", args->refit_output,
                  "Model path in the suggested refit command (default MODEL_<effect>.json)");
  cmd->add_option("--residual", args->residual,
                  "Residual of a continuous model: derivative (dx/dt from the recorded "
                  "differentiator), one-step (the one-step prediction error, no "
                  "differentiation: for fast sampling where derivative targets are biased), or "
                  "auto (the one with the smaller relative error)")
      ->capture_default_str();
  cmd->add_option("--hold", args->hold,
                  "Control between samples of the one-step predictions: zoh or linear")
      ->capture_default_str();
  cmd->callback([args] { RunDiagnose(*args); });
}

}  // namespace app
