// sindy diagnose MODEL.json DATA.csv [--json] [--report DIR] [--time NAME] [--episode NAME]
//   [--derivative SPEC] [--bins B] [--max-lag L] [--max-delay D] [--term EXPR]... [--criterion
//   bic|aicc] [--top N] [--refit-output PATH] [--residual derivative|one-step] [--hold zoh|linear]:
//   where the model fails (binned residuals, whiteness) and which physical effect is missing (the
//   catalogue ranked by error reduction ratio, confirmed on held-out rows), with the `sindy fit`
//   command that adds the winner.
#include <algorithm>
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
#include "validation/diagnose.hpp"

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
  std::string derivative = "auto";
  int bins = 5;
  int max_lag = 25;
  int max_delay = 5;
  std::vector<std::string> terms;
  std::vector<std::string> roles;
  int confirm_top = 5;
  int confirm_horizon = 10;
  std::string criterion = "bic";
  int top = 3;
  std::string refit_output;
  std::string residual = "auto";
  std::string hold = "zoh";
};


std::string Short(double value, int digits = 3) {
  if (std::isinf(value)) return "diverged";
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
                                        const std::string& output,
                                        const std::string& option = "--term") {
  const sysid::Provenance& provenance = model.provenance();
  std::vector<std::string> tokens = provenance.argv;
  if (tokens.empty() && !provenance.command.empty()) tokens = SplitShellWords(provenance.command);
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
  out << ' ' << option << ' ' << ShellQuote(term);
  if (!has_output) out << " -o " << ShellWord(output);
  return out.str();
}

sysid::Trajectory ReadData(const DiagnoseArgs& args, const sysid::SparseModel& model,
                           std::vector<std::pair<long, std::string>>* comments = nullptr) {
  sysid::TrajectoryColumns layout;
  layout.state = model.state_names();
  layout.control = model.control_names();
  layout.time = TimeColumnFor(args.time, model);
  if (!args.episode.empty()) layout.episode = args.episode;
  layout.Validate();
  sysid::Table table = sysid::ReadCsv(args.data);
  if (comments != nullptr) *comments = table.leading_comments;
  ApplyModelDerivations(table, model, layout);
  return sysid::MakeTrajectory(table, layout);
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

validation::DiagnoseOptions ParseOptions(const DiagnoseArgs& args) {
  validation::DiagnoseOptions options;
  options.residuals.num_bins = args.bins;
  options.residuals.max_lag = args.max_lag;
  options.effects.max_delay = args.max_delay;
  options.effects.user_terms = args.terms;
  options.confirm_top = args.confirm_top;
  options.confirm_horizon = args.confirm_horizon;
  for (const std::string& role : args.roles) {
    const std::size_t equals = role.find('=');
    if (equals == std::string::npos || equals == 0) {
      throw UsageError("--role '" + role + "': expected NAME=angle, NAME=position or NAME=rate");
    }
    try {
      options.effects.roles.emplace_back(role.substr(0, equals),
                                         validation::ParseVariableRole(role.substr(equals + 1)));
    } catch (const std::invalid_argument& e) {
      throw UsageError("--role " + role.substr(0, equals) + ": " + e.what());
    }
  }
  try {
    options.effects.criterion = validation::ParseInformationCriterion(args.criterion);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--criterion ") + e.what());
  }
  if (args.top < 1) throw UsageError("--top " + std::to_string(args.top) + ": must be >= 1");
  options.prediction.control_hold = ParseHoldOption(args.hold, "--hold");
  try {
    options.residual = validation::ParseResidualKind(args.residual);
    options.derivative = sysid::ParseDerivativeSpec(args.derivative);
    options.Validate();
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind("--", 0) == 0) throw UsageError(what);
    throw UsageError("--bins/--max-lag/--max-delay/--derivative: " + what);
  }
  return options;
}

// Where the model fails: one block per equation.
void PrintFailures(std::ostream& text, const DiagnoseArgs& args,
                   const validation::DiagnoseOptions& options, const validation::Diagnosis& d) {
  const std::string hold = integrators::ToString(options.prediction.control_hold);
  text << "Diagnosis of " << args.model << " on " << args.data << ": " << d.residuals.num_rows()
       << " regression rows in " << d.num_episodes << " episode(s); residual of ";
  if (d.residual_kind == "one-step") {
    text << "one-step prediction (x[k+1] - predicted x[k+1])/h, " << hold << " control hold";
  } else if (d.residual_kind == "derivative") {
    text << "dx/dt (derivative " << sysid::ToString(d.derivative)
         << (d.derivative_recorded ? ", as in the fit)" : ", not recorded in the model)");
  } else {
    text << "x[k+1]";
  }
  if (options.residual == validation::ResidualKind::kAuto && std::isfinite(d.one_step_error)) {
    text << " (auto: relative RMS residual " << Short(d.derivative_error)
         << " with the derivative targets, " << Short(d.one_step_error) << " one-step)";
  }
  if (d.switching_rows > 0) {
    text << "; " << d.switching_rows
         << " rows on the switching surfaces of the model's sign() terms left out (as `sindy fit` "
            "does by default)";
  }
  text << "\n\nWhere it fails\n";
  for (const validation::EquationResiduals& eq : d.analysis) {
    text << "  " << eq.state << " equation: RMS residual " << Short(eq.rms) << " (target RMS "
         << Short(eq.target_rms) << ")\n";
    if (eq.skipped) {
      text << "    not diagnosed: " << eq.skip_reason << '\n';
      continue;
    }
    if (eq.findings.empty()) text << "    no bin stands out; the residual is white\n";
    for (const std::string& f : eq.findings) text << "    - " << f << '\n';
  }
}

// The equations whose residual is structured but unexplained.
void PrintUnexplained(std::ostream& text, const validation::Diagnosis& d) {
  for (const validation::Diagnosis::Unexplained& u : d.unexplained) {
    std::string variables, tried;
    for (const std::string& v : u.variables) variables += (variables.empty() ? "" : " and ") + v;
    for (const std::string& t : u.tried) tried += (tried.empty() ? "" : ", ") + t;
    text << "\n" << u.state << " equation: the residual is structured but unexplained. It depends on "
         << variables << " (" << u.finding << "), but no catalogue effect";
    if (!tried.empty()) text << " and none of the forms tried (" << tried << ")";
    text << " explains it in a way the held-out simulation confirms. Try other terms of "
         << variables << " with --term";
    if (!u.suggested.empty()) {
      text << ", for instance";
      for (const std::string& t : u.suggested) text << " --term " << ShellQuote(t);
    }
    text << " (another power, a kink, a product, a ratio), or suspect an unmeasured state or "
         << "input.\n";
  }
}

// The terms that do not earn their place, each with the command that drops it.
void PrintRemovals(std::ostream& text, const DiagnoseArgs& args, const sysid::SparseModel& model,
                   const validation::Diagnosis& d) {
  std::vector<const validation::TermRemoval*> flagged;
  for (const validation::TermRemoval& r : d.removals) {
    if (r.spurious) flagged.push_back(&r);
  }
  if (d.removals.empty()) return;
  if (flagged.empty()) {
    text << "\nEvery active term earns its place (removing any raises the held-out "
         << validation::ToString(d.ranking.criterion) << " by more than 10, or the k-step "
         << "error).\n";
    return;
  }
  text << "\nProbably spurious terms (removing one and refitting raises the held-out "
       << validation::ToString(d.ranking.criterion)
       << " by less than 10 and not the held-out k-step error; the free-run error is shown, "
          "not decisive):\n";
  for (const validation::TermRemoval* r : flagged) {
    text << "  " << r->state << "' : " << Short(r->coefficient, 6) << " * " << r->term << "; d"
         << validation::ToString(d.ranking.criterion) << " of removal "
         << Short(r->criterion_change, 4) << "; held-out RMS " << Short(r->error_with) << " -> "
         << Short(r->error_without);
    if (r->simulation_check != 0) {
      text << "; " << r->check_horizon << "-step error " << Short(r->k_step_with) << " -> "
           << Short(r->k_step_without) << ", free run " << Short(r->free_run_with) << " -> "
           << Short(r->free_run_without);
    }
    text << '\n';
    int uses = 0;
    const int row = model.library().IndexOf(r->term);
    for (int k = 0; row >= 0 && k < model.state_dim(); ++k) uses += model.coefficients()(row, k) != 0.0;
    const std::string output = DefaultRefitOutput(args.model, "pruned");
    const std::optional<std::string> command = RefitCommand(model, r->term, output, "--exclude");
    if (uses > 1) {
      text << "    (also active in another equation: --exclude would drop it there too)\n";
    } else if (command) {
      text << "    drop it: " << *command << '\n';
    }
  }
}

// Which effect is missing: the top candidates per equation, the winner and the refit command.
void PrintEffects(std::ostream& text, const DiagnoseArgs& args, const sysid::SparseModel& model,
                  const validation::DiagnoseOptions& options, const validation::Diagnosis& d,
                  const std::optional<std::string>& command, const std::string& refit_output) {
  const validation::EffectRanking& ranking = d.ranking;
  const char* criterion = validation::ToString(ranking.criterion);
  text << "\nWhich effect is missing (ERR: share of the equation's remaining residual explained; "
       << criterion << " change on " << ranking.held_out_rows << " held-out rows)\n";
  for (const std::string& state : model.state_names()) {
    text << "  " << state << " equation:\n";
    const auto analysed = std::find_if(d.analysis.begin(), d.analysis.end(),
                                       [&](const auto& eq) { return eq.state == state; });
    if (analysed != d.analysis.end() && analysed->skipped) {
      text << "    not diagnosed: " << analysed->skip_reason << '\n';
      continue;
    }
    int shown = 0;
    for (const validation::EffectCandidate& c : ranking.candidates) {
      if (c.state != state || shown >= args.top) continue;
      ++shown;
      text << "    " << shown << ". " << c.label << ": + " << Short(c.coefficient, 6) << " * "
           << c.term << "; ERR " << Short(c.err) << "; held-out RMS " << Short(c.error_before)
           << " -> " << Short(c.error_after) << "; d" << criterion << ' '
           << Short(c.criterion_change, 4)
           << (c.significant ? "; significant" : "; not significant");
      if (c.simulation_check != 0) {
        text << "; held-out " << c.check_horizon << "-step error " << Short(c.k_step_before)
             << " -> " << Short(c.k_step_after) << ", free run " << Short(c.free_run_before)
             << " -> " << Short(c.free_run_after)
             << (c.simulation_check > 0 ? " (confirmed by simulation)"
                                        : " (REFUTED by simulation: not proposed)");
      }
      text << '\n';
    }
  }
  const bool refuted = std::any_of(ranking.candidates.begin(), ranking.candidates.end(),
                                   [](const auto& c) { return c.significant && c.simulation_check < 0; });
  if (!ranking.winner() && refuted) {
    text << "\nNo effect is proposed: the significant candidates lower the held-out " << criterion
         << " of the regression but raise the held-out simulation error (k-step or free run), "
         << "so they fit the derivative targets, not the dynamics.\n";
    return;
  }
  if (!ranking.winner()) {
    text << "\nNo effect in the catalogue is significant: none lowers the held-out " << criterion
         << " by more than " << Short(options.effects.min_criterion_drop)
         << " and the held-out error by at least "
         << Short(100.0 * options.effects.min_improvement) << "%.\n";
    return;
  }
  const validation::EffectCandidate& w = ranking.candidates[*ranking.winner()];
  text << "\nMost likely missing: " << w.label << " in the " << w.state << " equation (" << w.term
       << ", coefficient " << Short(w.coefficient, 6) << ")\n";
  if (w.simulation_check == 0 && options.confirm_top > 0) {
    text << "  not checked by simulation ("
         << (w.family == validation::EffectFamily::kDelay
                 ? "a delay is not a term the model can simulate"
                 : "no candidate checked before it was confirmed")
         << "): only the regression supports it\n";
  }
  const std::vector<std::size_t> ties = ranking.ties();
  if (!ties.empty()) {
    text << "  a tie: the held-out " << criterion << " does not decide (within 10) between it and";
    for (std::size_t j = 0; j < ties.size(); ++j) {
      const validation::EffectCandidate& c = ranking.candidates[ties[j]];
      text << (j == 0 ? " " : "; ") << c.label << " (" << c.term << ", d" << criterion << ' '
           << Short(c.criterion_change, 4) << ")";
    }
    text << "; the refit below takes the first; try the others too\n";
  }
  if (w.family == validation::EffectFamily::kDelay) {
    text << "A delay is not a library term: add a column holding " << w.variable << " shifted "
         << w.lag << " sample(s) later (" << w.term << ") and fit with it as the control.\n";
  }
  if (command) {
    text << "Refit with it:\n  " << *command << "\nthen check the error falls:\n  "
         << ProgramName() << " compare " << ShellWord(refit_output) << ' ' << ShellWord(args.data)
         << " --baseline " << ShellWord(args.model) << '\n';
  } else if (d.refit_candidate) {
    text << "The model file records no `sindy fit` command: add --term "
         << ShellQuote(ranking.candidates[*d.refit_candidate].term)
         << " to the command that made it.\n";
  }
}

void RunDiagnose(const DiagnoseArgs& args) {
  validation::DiagnoseOptions options = ParseOptions(args);
  const sysid::SparseModel model = sysid::SparseModel::Load(args.model);
  std::vector<std::pair<long, std::string>> comments;
  const sysid::Trajectory data = ReadData(args, model, &comments);
  // Roles the data file declares ("# role: x=position, v=rate" before the header); a --role for
  // the same state wins.
  for (const auto& [name, role] : validation::RolesFromComments(comments, args.data)) {
    auto& roles = options.effects.roles;
    const bool given = std::any_of(roles.begin(), roles.end(),
                                   [&](const auto& r) { return r.first == name; });
    const bool state = std::find(model.state_names().begin(), model.state_names().end(),
                                 name) != model.state_names().end();
    if (!given && state) roles.emplace_back(name, role);
  }
  // The report directory is refused (if it is not ours) before the work, nothing written.
  if (!args.report.empty()) sysid::ReportDirectory::Check(args.report);
  const validation::Diagnosis d = [&] {
    try {
      return validation::Diagnose(model, data, options);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());  // a --term naming an unknown variable or not finite, too few rows
    }
  }();
  std::optional<std::string> command;
  std::string refit_output;
  if (d.refit_candidate) {
    const validation::EffectCandidate& c = d.ranking.candidates[*d.refit_candidate];
    refit_output = args.refit_output.empty()
                       ? DefaultRefitOutput(args.model, validation::ToString(c.family))
                       : args.refit_output;
    command = RefitCommand(model, c.term, refit_output);
  }
  std::ostringstream text;
  PrintFailures(text, args, options, d);
  PrintEffects(text, args, model, options, d, command, refit_output);
  PrintUnexplained(text, d);
  PrintRemovals(text, args, model, d);
  std::string report_note;
  if (!args.report.empty()) {
    report_note = WriteReportDir(args, model, d.residuals, d.analysis, d.ranking, text.str(),
                                 command);
  }
  if (args.json) {
    nlohmann::json doc = nlohmann::json::parse(validation::DiagnosisJson(d));
    doc["model"] = args.model;
    doc["data"] = args.data;
    doc["fit_command"] = command ? nlohmann::json(*command) : nlohmann::json();
    doc["refit_output"] = command ? nlohmann::json(refit_output) : nlohmann::json();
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
                  "dx/dt method when the model file records none: auto, fd (= fd2), fd2, fd4, "
                  "savgol:WINDOW:ORDER")
      ->capture_default_str();
  cmd->add_option("--bins", args->bins, "Quantile bins per variable")->capture_default_str();
  cmd->add_option("--max-lag", args->max_lag, "Correlogram lags -L..L [samples]")
      ->capture_default_str();
  cmd->add_option("--max-delay", args->max_delay, "Input delays tried, 1..D samples")
      ->capture_default_str();
  cmd->add_option("--term", args->terms, "An extra candidate term of your own, repeatable");
  cmd->add_option("--confirm-top", args->confirm_top,
                  "Check the first N significant candidates by simulation: each is added and "
                  "refitted, and one that raises the held-out k-step or free-run error is refuted "
                  "and never proposed (0: no check)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--confirm-horizon", args->confirm_horizon,
                  "k of the k-step error of that check [samples]")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--role", args->roles,
                  "NAME=angle|position|rate, repeatable: what a state is, so that only fitting "
                  "effects are proposed (friction and drag on rates, stiffness on positions and "
                  "angles, rotated gravity on angles only). Default: inferred from the model's "
                  "kinematics (x' = v makes v a rate and x a position or angle)");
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
