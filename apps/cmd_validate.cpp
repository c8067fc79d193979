// `sindy validate [--env NAME|all] [--seed S] [--json] [--report DIR]`: the paper's identification
// protocol per env (envs::Protocol, envs/protocol.hpp) and the validation gate
// (validation/accuracy.hpp). Exit 1 when a gate fails. `sindy validate --ablation [--seeds N]`:
// the recipe ablation (validation::RecipeAblation), a report that exits 0.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "envs/env.hpp"
#include "sysid/csv.hpp"
#include "sysid/files.hpp"
#include "validation/accuracy.hpp"
#include "validation/stick_slip.hpp"

namespace app {
namespace {

struct ValidateCliOptions {
  std::string env = "all";
  std::uint64_t seed = 0;
  bool json = false;
  std::string report_dir;
  double tolerance = 5e-5;
  bool noise_table = false;
  std::string stick_slip_data;
  bool ablation = false;
  int seeds = 5;  // --seeds: of the ablation
  bool seeds_given = false;
};

// The horizons printed in the human and markdown reports.
std::vector<int> ReportHorizons(const validation::PredictionSummary& p) {
  std::vector<int> horizons;
  for (int h : {1, 5, 10, 20, 50, 100, 200, 500, 1000}) {
    if (h <= p.multi_step_error.rows()) horizons.push_back(h);
  }
  if (p.multi_step_error.rows() > 0 && horizons.back() != p.multi_step_error.rows()) {
    horizons.push_back(static_cast<int>(p.multi_step_error.rows()));
  }
  return horizons;
}

std::string HorizonText(const validation::PredictionSummary& p) {
  if (p.valid_horizon) return std::to_string(*p.valid_horizon) + " steps";
  return "> " + std::to_string(p.multi_step_error.rows()) + " steps (never passed)";
}

std::string Fixed(double value, int digits) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(digits) << value;
  return out.str();
}
std::string Short(double value) {
  std::ostringstream out;
  out << std::setprecision(3) << value;
  return out.str();
}

// `--noise-table`: the markdown tables of validation::NoiseRobustness and NoiseSeedStudy.
void PrintNoiseTable(std::uint64_t seed) {
  const std::vector<validation::NoiseRow> rows = validation::NoiseRobustness(seed);
  std::cout << "Coefficient error against measurement noise (Gaussian, sigma = level x the state's "
               "standard deviation; seed "
            << seed
            << "). max err = max |Xi - Xi*| over all entries; rel. err = ||Xi - Xi*||_F / "
               "||Xi*||_F; worst = max over the true terms of |xi - xi*| / |xi*|; support = true "
               "terms found / spurious / missed.\n\n"
            << "| system | derivative | recipe | noise | max err | rel. err | worst | support |\n"
            << "|---|---|---|---|---|---|---|---|\n";
  for (const validation::NoiseRow& row : rows) {
    std::cout << "| " << row.system << " | " << row.derivative << " | " << row.recipe << " | "
              << Short(100.0 * row.noise) << "% | ";
    if (row.failed) {
      std::cout << "fit failed | | | " << row.note << " |\n";
    } else {
      std::cout << Short(row.max_error) << " | " << Short(row.relative_error) << " | "
                << Short(100.0 * row.worst_relative) << "% | " << row.found << "/" << row.spurious
                << "/" << row.missed << " |\n";
    }
  }
  const std::vector<validation::NoiseSummaryRow> study = validation::NoiseSeedStudy(5);
  std::cout << "\nThe spread over 5 noise draws (seeds fixed in the code): draws with the right "
               "support, and the median and largest over the draws of the worst relative "
               "coefficient error (a dropped term counts as 100%) and of rel. err.\n\n"
            << "| system | method | recipe | noise | right support | worst, median | worst, max "
               "| rel. err, median | rel. err, max |\n"
            << "|---|---|---|---|---|---|---|---|---|\n";
  for (const validation::NoiseSummaryRow& row : study) {
    std::cout << "| " << row.system << " | " << row.method << " | " << row.recipe << " | "
              << Short(100.0 * row.noise) << "% | " << row.support_right << "/" << row.draws
              << " | " << Short(100.0 * row.worst_relative_median) << "% | "
              << Short(100.0 * row.worst_relative_max) << "% | "
              << Short(100.0 * row.relative_error_median) << "% | "
              << Short(100.0 * row.relative_error_max) << "% |\n";
  }
}

// `--ablation`: the markdown table of validation::RecipeAblation for `ids`, or its JSON.
void PrintAblation(const std::vector<std::string>& ids, int seeds,
                   const validation::ValidationOptions& options, bool json) {
  std::vector<validation::AblationRow> rows;
  for (const std::string& id : ids) {
    for (validation::AblationRow& row : validation::RecipeAblation(id, seeds, options)) {
      rows.push_back(std::move(row));
    }
  }
  if (json) {
    std::cout << validation::RecipeAblationJson(rows) << '\n';
    return;
  }
  const std::uint64_t last = options.seed + static_cast<std::uint64_t>(seeds) - 1;
  std::cout << "Recipe ablation over seeds " << options.seed << "-" << last
            << ": the fitting rollout explored as the paper does or as the gated recipe does "
               "(project's) or, where it differs, as the RL trainer does (training's), fitted "
               "by the literal recipe's STLSQ or the gated recipe's "
               "best-subset selection, judged by the gate. Medians are over the seeds (the "
               "lower one for an even count); '> H' means the error never passed 5% of the range "
               "within the H steps evaluated.\n\n"
            << "| env | exploration | fitter | gate passed | median P' | median max coef. error "
               "| valid horizon (median) |\n"
            << "|---|---|---|---|---|---|---|\n";
  for (const validation::AblationRow& row : rows) {
    std::string exploration = std::string(validation::ToString(row.exploration)) + "'s";
    if (row.exploration == validation::AblationExploration::kProject && row.same_as_paper) {
      exploration += " = paper's";
    }
    std::cout << "| " << row.env_id << " | " << exploration << " (" << row.policy << ") | "
              << validation::ToString(row.fitter) << " | " << row.passed << "/"
              << row.seeds.size() << " | " << row.median_nonzero << " | "
              << (row.median_max_coefficient_error ? Short(*row.median_max_coefficient_error)
                                                   : std::string("n/a"))
              << " | " << (row.median_never_passed ? "> " : "") << row.median_horizon << " |\n";
  }
}

// The coefficient rows of both recipes side by side, keyed by (state, term).
struct CoefficientLine {
  std::string state, term;
  std::optional<double> truth;
  double paper = 0.0, gated = 0.0;
};
std::vector<CoefficientLine> MergeCoefficients(const validation::EnvValidation& v) {
  std::vector<CoefficientLine> lines;
  auto find = [&](const std::string& state, const std::string& term) -> CoefficientLine& {
    for (CoefficientLine& line : lines) {
      if (line.state == state && line.term == term) return line;
    }
    lines.push_back({state, term, std::nullopt, 0.0, 0.0});
    return lines.back();
  };
  for (const auto& row : v.gated.check.coefficients) {
    CoefficientLine& line = find(row.state, row.term);
    line.truth = row.truth;
    line.gated = row.recovered;
  }
  for (const auto& row : v.paper.check.coefficients) {
    CoefficientLine& line = find(row.state, row.term);
    if (row.truth) line.truth = row.truth;
    line.paper = row.recovered;
  }
  return lines;
}

void PrintRecipeSummary(std::ostream& out, const validation::RecipeResult& r, bool markdown) {
  const validation::ModelCheck& c = r.check;
  if (markdown) {
    out << "| " << r.name << " | " << c.num_parameters << " | " << c.num_nonzero << " | "
        << (c.max_coefficient_error ? Short(*c.max_coefficient_error) : "n/a") << " | "
        << c.terms_found << "/" << c.terms_spurious << "/" << c.terms_missed << " | "
        << Short(c.prediction.one_step_error.maxCoeff()) << " | " << HorizonText(c.prediction)
        << " | " << (r.rank_deficient ? "yes (rank " + std::to_string(r.rank) + ")" : "no") << " | "
        << (c.gate.passed ? "pass" : "fail") << " |\n";
    return;
  }
  out << "  recipe " << r.name << ": " << r.description << "\n"
      << "    exploration " << r.exploration << "; " << r.coverage.samples
      << " transitions fitted, " << r.coverage.excluded << " excluded at clips or walls, "
      << r.coverage.after_termination << " stepped on after termination\n";
  if (r.model) {
    std::istringstream equations(r.model->Equations(4));
    for (std::string line; std::getline(equations, line);) out << "    " << line << "\n";
  }
  out << "    P = " << c.num_parameters << ", P' = " << c.num_nonzero
      << (r.rank_deficient
              ? ", library rank-deficient on the data (rank " + std::to_string(r.rank) + ")"
              : "")
      << "\n";
  if (c.max_coefficient_error) {
    out << "    largest coefficient error " << Short(*c.max_coefficient_error)
        << "; support: " << c.terms_found << " true terms found, " << c.terms_spurious
        << " spurious, " << c.terms_missed << " missed\n";
  }
  out << "    one-step error (fraction of range):";
  for (int i = 0; i < c.prediction.one_step_error.size(); ++i) {
    out << ' ' << c.prediction.state_names[i] << ' ' << Short(c.prediction.one_step_error[i]);
  }
  out << "\n    multi-step error (worst state, fraction of range):";
  for (int h : ReportHorizons(c.prediction)) {
    out << " h=" << h << ' ' << Short(c.prediction.multi_step_error.row(h - 1).maxCoeff());
  }
  out << "\n    horizon where the error passes 5% of the range: " << HorizonText(c.prediction)
      << "\n"
      << "    gate: " << (c.gate.passed ? "passed" : "FAILED") << "\n";
  for (const std::string& reason : c.gate.reasons) out << "      - " << reason << "\n";
}

void PrintHuman(std::ostream& out, const validation::EnvValidation& v) {
  out << v.env_id << ": " << (v.passed() ? "PASSED" : "FAILED") << "\n"
      << "  protocol: one rollout of R = " << v.rollout_steps << " steps, policy " << v.policy
      << ", library " << v.library_spec << ", STLSQ threshold " << v.fit_threshold << "\n"
      << "  paper's Table 1: P = " << v.paper_parameters << ", P' = " << v.paper_nonzero << "\n"
      << "  fitting data of the gated recipe (" << v.gated.name << ") covers:";
  for (int i = 0; i < v.gated.coverage.low.size(); ++i) {
    out << ' ' << v.gated.check.prediction.state_names[i] << " [" << Short(v.gated.coverage.low[i])
        << ", " << Short(v.gated.coverage.high[i]) << "]";
  }
  out << " control [" << Short(v.gated.coverage.control_low) << ", "
      << Short(v.gated.coverage.control_high) << "]\n  test data range:";
  const auto& p = v.gated.check.prediction;
  for (int i = 0; i < p.state_range.size(); ++i) {
    out << ' ' << p.state_names[i] << ' ' << Short(p.state_range[i]);
  }
  out << " (" << p.test_rollouts << " fresh rollouts, " << p.test_transitions
      << " transitions scored, " << p.transitions_at_limits
      << " after a clip or wall not scored)\n";
  if (!v.gated.check.max_coefficient_error) {
    out << "  prediction gate: the 5% horizon must reach " << v.min_horizon
        << " steps (median survival of a random policy on the real env)\n";
  }
  PrintRecipeSummary(out, v.paper, false);
  if (v.gated.name != v.paper.name) PrintRecipeSummary(out, v.gated, false);
  if (v.gated.check.max_coefficient_error) {
    out << "  coefficients (x[k+1]):\n    " << std::left << std::setw(12) << "state"
        << std::setw(18) << "term" << std::right << std::setw(12) << "true" << std::setw(12)
        << "paper" << std::setw(13) << v.gated.name << "\n";
    for (const CoefficientLine& line : MergeCoefficients(v)) {
      out << "    " << std::left << std::setw(12) << line.state << std::setw(18) << line.term
          << std::right << std::setw(12) << Fixed(line.truth.value_or(0.0), 6) << std::setw(12)
          << Fixed(line.paper, 6) << std::setw(13) << Fixed(line.gated, 6) << "\n";
    }
  }
  out << "\n";
}

// DIR/report.md with one plot per env (multi-step error against the horizon, both recipes).
void WriteReport(sysid::ReportDirectory& report,
                 const std::vector<validation::EnvValidation>& results) {
  const std::filesystem::path& dir = report.staging();
  std::ostringstream md;
  md << "# sindy validate\n\nThe paper's protocol (Section 4, Table 1) per env: one real rollout, "
        "discrete-time SINDy, STLSQ threshold 0.0009. Errors are RMS over fresh rollouts (other "
        "seeds and policies), as a fraction of each state's range in those rollouts.\n\n";
  for (const validation::EnvValidation& v : results) {
    const std::string alias = envs::GetTask(v.env_id).spec().alias;
    md << "## " << v.env_id << " — " << (v.passed() ? "passed" : "FAILED") << "\n\n"
       << "R = " << v.rollout_steps << " (" << v.policy << " policy), library `" << v.library_spec
       << "`. Gated recipe's rollout (" << v.gated.exploration << "): " << v.gated.coverage.samples
       << " transitions fitted, " << v.gated.coverage.excluded << " excluded at clips, "
       << v.gated.coverage.after_termination
       << " stepped on after the env terminated. Paper's Table 1: P = " << v.paper_parameters
       << ", P' = " << v.paper_nonzero << ".\n\n"
       << "| recipe | P | P' | max coef. error | support found/spurious/missed | one-step error | "
          "5% horizon | rank-deficient | gate |\n|---|---|---|---|---|---|---|---|---|\n";
    PrintRecipeSummary(md, v.paper, true);
    if (v.gated.name != v.paper.name) PrintRecipeSummary(md, v.gated, true);
    md << "\n";
    for (const std::string& reason : v.gated.check.gate.reasons) md << "- gate: " << reason << "\n";
    if (v.gated.check.max_coefficient_error) {
      md << "\n| state | term | true | paper | " << v.gated.name << " |\n|---|---|---|---|---|\n";
      for (const CoefficientLine& line : MergeCoefficients(v)) {
        md << "| " << line.state << " | `" << line.term << "` | "
           << Fixed(line.truth.value_or(0.0), 6) << " | " << Fixed(line.paper, 6) << " | "
           << Fixed(line.gated, 6) << " |\n";
      }
    } else {
      md << "\nPrediction gate: the 5% horizon must reach " << v.min_horizon << " steps.\n";
    }
    // The error curves and the plot.
    const auto& gated = v.gated.check.prediction.multi_step_error;
    const auto& paper = v.paper.check.prediction.multi_step_error;
    std::ostringstream data;
    data << "# horizon paper " << v.gated.name << "\n";
    for (Eigen::Index h = 0; h < std::max(gated.rows(), paper.rows()); ++h) {
      data << h + 1 << ' ' << (h < paper.rows() ? paper.row(h).maxCoeff() : NAN) << ' '
           << (h < gated.rows() ? gated.row(h).maxCoeff() : NAN) << "\n";
    }
    // File names relative to the report directory: gnuplot runs there.
    const std::filesystem::path dat = alias + "_error.dat";
    const std::filesystem::path png = alias + "_error.png";
    report.Write(dat.string(), data.str());
    std::ostringstream script;
    // gnuplot writes a hidden temporary (Commit never moves hidden files), renamed when it succeeds.
    const std::string staged_png = "." + png.string() + ".tmp";
    script << "set terminal pngcairo size 800,480\nset output '" << staged_png << "'\n"
           << "set logscale y\nset format y '10^{%L}'\nset yrange [*:2e3]\nset xlabel 'horizon [steps]'\nset ylabel 'RMS error / state range'\n"
           << "set title '" << v.env_id << ": multi-step prediction error (worst state)'\n"
           << "set key left top\nplot '" << dat.string()
           << "' using 1:2 with lines title 'paper', '" << dat.string()
           << "' using 1:3 with lines title '" << v.gated.name
           << "', 0.05 with lines dashtype 2 title '5% of range'\n";
    const std::string gp = alias + "_error.gp";
    report.Write(gp, script.str());
    const std::string command =
        "cd " + ShellQuote(dir.string()) + " && gnuplot " + ShellQuote(gp) + " 2>/dev/null";
    std::error_code renamed;
    if (std::system(command.c_str()) == 0 && std::filesystem::exists(dir / staged_png) &&
        (std::filesystem::rename(dir / staged_png, dir / png, renamed), !renamed)) {
      md << "\n![" << v.env_id << " error](" << png.filename().string() << ")\n\n";
    } else {
      md << "\n(gnuplot failed; the curves are in " << dat.filename().string() << ")\n\n";
    }
  }
  report.Write("report.md", md.str());
  report.Commit();  // replaces only the files of an earlier report of ours
}

// `--stick-slip-data FILE`: the simulated drive of validation/stick_slip.hpp as CSV (t, x, F).
void WriteStickSlipData(const ValidateCliOptions& options) {
  validation::StickSlipOptions drive;
  drive.seed = options.seed == 0 ? 1 : options.seed;
  const sysid::Trajectory data = validation::SimulateStickSlip(drive);
  const sysid::Episode& e = data.episodes.front();
  Eigen::MatrixXd values(e.num_samples(), 3);
  values << e.t, e.x, e.u;
  sysid::WriteCsv(options.stick_slip_data, {"t", "x", "F"}, values);
  std::cout << "wrote " << options.stick_slip_data << ": " << e.num_samples()
            << " samples of a simulated stick-slip drive (seed " << drive.seed << "; m = "
            << drive.mass << " kg, Coulomb " << drive.coulomb << " N, viscous " << drive.viscous
            << " N s/m, " << drive.rate << " Hz, encoder " << drive.quantisation
            << " m, timing jitter " << drive.jitter << " of a step)\n";
}

void RunValidate(const ValidateCliOptions& options) {
  if (options.seeds < 1) {
    throw UsageError("--seeds " + std::to_string(options.seeds) + ": expected an integer >= 1");
  }
  if (options.ablation &&
      (options.noise_table || !options.stick_slip_data.empty() || !options.report_dir.empty())) {
    throw UsageError(
        "--ablation prints its own table; it takes --env, --seed, --seeds, --tolerance and --json "
        "only (not --noise-table, --stick-slip-data or --report)");
  }
  if (!options.ablation && options.seeds_given) {
    throw UsageError("--seeds " + std::to_string(options.seeds) +
                     ": applies to --ablation only (validate runs one seed: --seed)");
  }
  if (!options.stick_slip_data.empty()) {
    WriteStickSlipData(options);
    return;
  }
  if (options.noise_table) {
    PrintNoiseTable(options.seed);
    return;
  }
  std::vector<std::string> ids;
  if (options.env == "all") {
    ids = validation::ValidatedEnvIds();
  } else {
    try {
      ids.push_back(envs::ResolveEnvId(options.env));
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--env: ") + e.what());
    }
  }
  if (!(options.tolerance > 0.0) || !std::isfinite(options.tolerance)) {
    throw UsageError("--tolerance " + sysid::FormatDouble(options.tolerance) +
                     ": expected a finite number > 0");
  }
  // The report directory before the minutes of work, so that a refused or unwritable one fails
  // at once (its staging directory is made now).
  std::optional<sysid::ReportDirectory> report;
  if (!options.report_dir.empty()) {
    try {
      report.emplace(options.report_dir, "validate");
    } catch (const std::exception& e) {
      throw UsageError(e.what());
    }
  }
  validation::ValidationOptions validation_options;
  validation_options.seed = options.seed;
  validation_options.coefficient_tolerance = options.tolerance;
  if (options.ablation) {
    PrintAblation(ids, options.seeds, validation_options, options.json);
    return;  // a report, not a gate: exit 0
  }
  std::vector<validation::EnvValidation> results;
  bool passed = true;
  for (const std::string& id : ids) {
    results.push_back(validation::ValidateEnv(id, validation_options));
    passed = passed && results.back().passed();
  }
  if (report) WriteReport(*report, results);
  if (options.json) {
    std::cout << validation::ValidationReportJson(results, options.seed) << '\n';
  } else {
    for (const auto& v : results) PrintHuman(std::cout, v);
    std::cout << (passed ? "all gates passed" : "a gate FAILED") << '\n';
  }
  if (!passed) throw MethodFailure("validation gate failed");
}

}  // namespace

void AddValidateCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{70, &AddValidateCommand};
}  // namespace

void AddValidateCommand(CLI::App& app) {
  auto options = std::make_shared<ValidateCliOptions>();
  CLI::App* command = app.add_subcommand(
      "validate",
      "Reproduce the paper's identification protocol per env (one rollout, discrete SINDy, "
      "threshold 0.0009) and apply the validation gate: exact coefficients (to 5e-5) and support "
      "for Pendulum and MountainCar, multi-step prediction for all. Exit 1 if a gate fails.");
  command->add_option("--env", options->env, "An env id or alias (sindy envs), or all")
      ->capture_default_str();
  command
      ->add_option("--seed", options->seed,
                   "Seed of the fitting rollout; test rollouts use seed+1000..")
      ->capture_default_str();
  command
      ->add_option("--tolerance", options->tolerance,
                   "Coefficient gate: |recovered - true| must not exceed this (the paper's 4 "
                   "decimals: 5e-5)")
      ->capture_default_str();
  command->add_flag(
      "--noise-table", options->noise_table,
      "Print the noise-robustness table (markdown): Pendulum (discrete) and Lorenz "
      "(continuous) against measurement noise 0, 0.1%, 1%, 5%, per derivative method");
  command->add_option(
      "--stick-slip-data", options->stick_slip_data,
      "Write FILE (CSV: t, x, F): 25 s of a simulated linear drive with Coulomb and viscous "
      "friction at 1 kHz, a 10 um encoder and timing jitter (seed --seed, 0 means 1): the data of "
      "the README's stick-slip walk-through");
  command->add_flag(
      "--ablation", options->ablation,
      "Print the recipe ablation (markdown): per env, the paper's and the gated recipe's "
      "exploration crossed with STLSQ and best-subset selection, gate passes over --seeds seeds "
      "from --seed; exit 0");
  command->add_option("--seeds", options->seeds, "Seeds of --ablation (>= 1)")
      ->capture_default_str();
  command->add_flag("--json", options->json, "Print one JSON object instead of the report");
  command->add_option(
      "--report", options->report_dir,
      "Write DIR/report.md with the tables and gnuplot plots of the prediction error");
  command->callback([options, command] {
    options->seeds_given = command->count("--seeds") > 0;
    RunValidate(*options);
  });
}

}  // namespace app
