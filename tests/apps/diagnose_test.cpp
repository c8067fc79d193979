// End-to-end tests of `sindy diagnose` on data with a hidden effect that the fitted library lacks:
// fit without it -> diagnose -> refit with the printed command -> compare against the old model.
// Each asserts that the right effect is ranked first, that the free run improves, and that the
// coefficient comes back; and, on data without a hidden effect, that nothing is significant.
#include <boost/test/unit_test.hpp>
#include <cstdio>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "envs/env.hpp"
#include "integrators/cvode.hpp"
#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "readme_util.hpp"
#include "sanitized.hpp"
#include "test_util.hpp"

using test_util::Contains;
using test_util::Quote;
using test_util::ReadText;
using test_util::RunCommand;
using test_util::RunSindy;
using test_util::SindyExe;
using test_util::TempDir;
using test_util::WriteText;

namespace {

// Recorded samples: one row per sample, `names` columns after the episode and time.
struct Recording {
  std::vector<std::string> names;         // state then control names
  std::vector<std::vector<double>> rows;  // episode, t, values...
  std::string Csv() const {
    std::ostringstream csv;
    csv << "episode,t";
    for (const std::string& n : names) csv << ',' << n;
    csv << '\n';
    for (const auto& row : rows) {
      for (std::size_t j = 0; j < row.size(); ++j) {
        csv << (j ? "," : "") << sysid::FormatDouble(row[j]);
      }
      csv << '\n';
    }
    return csv.str();
  }
};

// Adds Gaussian noise of `fraction` × (the column's standard deviation) to the state columns
// (columns 2..2+num_states), seeded.
void AddNoise(Recording& rec, int num_states, double fraction, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int s = 0; s < num_states; ++s) {
    double sum = 0.0, sum_squares = 0.0;
    for (const auto& row : rec.rows) {
      sum += row[2 + s];
      sum_squares += row[2 + s] * row[2 + s];
    }
    const double n = static_cast<double>(rec.rows.size());
    const double sd = std::sqrt(std::max(sum_squares / n - (sum / n) * (sum / n), 0.0));
    for (auto& row : rec.rows) row[2 + s] += fraction * sd * normal(rng);
  }
}

// The Gymnasium pendulum (envs), random torques, with `effects`; the torque column is the command
// u[k]; with `delay` > 0 the env receives u[k - delay] instead (an actuator acting late).
Recording PendulumEnv(const envs::Effects& effects, int episodes, int steps, unsigned seed,
                      int delay = 0) {
  const auto env = envs::MakeEnv("pendulum", effects);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> torque(-2.0, 2.0);
  Recording rec;
  rec.names = {"theta", "theta_dot", "torque"};
  for (int e = 0, attempt = 0; e < episodes; ++attempt) {
    env->Reset(seed + static_cast<unsigned>(attempt));
    std::vector<std::vector<double>> episode;
    bool clipped = false;
    std::vector<double> commands;
    for (int k = 0; k <= steps; ++k) {
      const Eigen::VectorXd x = env->state();
      const double u = torque(rng);
      commands.push_back(u);
      episode.push_back({double(e), 0.05 * k, x[0], x[1], envs::RoundToFloat32(u)});
      clipped = clipped || std::abs(x[1]) >= 7.99;
      if (k == steps) break;
      const double applied = k >= delay ? commands[k - delay] : 0.0;
      env->Step(Eigen::VectorXd::Constant(1, applied));
    }
    // An episode that reaches the env's speed clip |theta_dot| = 8 is dropped: the clip is not
    // one of the effects under test.
    if (clipped) continue;
    rec.rows.insert(rec.rows.end(), episode.begin(), episode.end());
    ++e;
  }
  return rec;
}

// An independent continuous-time system integrated by CVODE (rtol 1e-10), sampled every dt with
// the smooth input u(t) evaluated inside the vector field (so the sampled u is exact).
Recording Continuous(
    const std::vector<std::string>& names, const Eigen::VectorXd& x0, double dt, int samples,
    const std::function<double(double)>& input,
    const std::function<void(const Eigen::VectorXd&, double, Eigen::Ref<Eigen::VectorXd>)>& f) {
  const int n = static_cast<int>(x0.size());
  const integrators::FunctionOde ode(
      n, 0,
      [&](double t, const Eigen::Ref<const Eigen::VectorXd>& x,
          const Eigen::Ref<const Eigen::VectorXd>&,
          Eigen::Ref<Eigen::VectorXd> dxdt) { f(x, input(t), dxdt); });
  integrators::CvodeOptions options;
  options.relative_tolerance = 1e-10;
  options.absolute_tolerance = 1e-12;
  options.max_step_size = dt / 4;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(samples, 0.0, dt * (samples - 1));
  const integrators::SimulationResult run =
      integrators::CvodeIntegrator(options).Integrate(ode, x0, times, Eigen::MatrixXd(samples, 0));
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  Recording rec;
  rec.names = names;
  for (int k = 0; k < samples; ++k) {
    std::vector<double> row = {0.0, times[k]};
    for (int s = 0; s < n; ++s) row.push_back(run.states(k, s));
    row.push_back(input(times[k]));
    rec.rows.push_back(row);
  }
  return rec;
}

// Pendulum θ'' = −9.81 sin θ + 2 u − μ sign(θ'), μ = 0.5 rad/s², from (1, 0) for 20 s.
constexpr double kPendulumFriction = 0.5;
Recording CoulombPendulum() {
  return Continuous(
      {"theta", "omega", "u"}, Eigen::Vector2d(1.0, 0.0), 0.01, 2001,
      [](double t) { return std::sin(1.3 * t) + 0.5 * std::sin(3.1 * t + 1.0); },
      [](const Eigen::VectorXd& x, double u, Eigen::Ref<Eigen::VectorXd> dxdt) {
        const double sign = x[1] > 0 ? 1.0 : (x[1] < 0 ? -1.0 : 0.0);
        dxdt[0] = x[1];
        dxdt[1] = -9.81 * std::sin(x[0]) + 2.0 * u - kPendulumFriction * sign;
      });
}

// Cart  x'' = u − c v|v|,  c = 0.4 (1/m), from rest for 20 s.
constexpr double kCartDrag = 0.4;
Recording DragCart() {
  return Continuous(
      {"x", "v", "u"}, Eigen::Vector2d(0.0, 0.0), 0.01, 2001,
      [](double t) { return 2.0 * std::sin(0.7 * t) + 1.0 * std::sin(1.9 * t + 0.5); },
      [](const Eigen::VectorXd& x, double u, Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = u - kCartDrag * x[1] * std::abs(x[1]);
      });
}

// One pass of the loop.
struct LoopResult {
  nlohmann::json diagnosis;
  nlohmann::json first;   // the first-ranked candidate of the asked equation
  double old_rmse = 0.0;  // free-run RMSE of that state, old and new model
  double new_rmse = 0.0;
  std::optional<sysid::SparseModel> refit;
};

nlohmann::json FirstFor(const nlohmann::json& diagnosis, const std::string& state) {
  for (const nlohmann::json& e : diagnosis.at("effects")) {
    if (e.at("state") == state) return e;
  }
  return nlohmann::json();
}

// Fits DATA with `fit_options`, diagnoses, and (when `refit`) runs the printed fit command and
// compares the two models' free runs of `state`.
LoopResult RunLoop(const TempDir& dir, const Recording& rec, const std::string& fit_options,
                   const std::string& state, bool refit = true,
                   const std::string& compare_options = "") {
  WriteText(dir / "data.csv", rec.Csv());
  const auto fit = RunSindy(
      "fit " + Quote(dir / "data.csv") + " " + fit_options + " -o " + Quote(dir / "old.json"),
      dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const auto diagnose =
      RunSindy("diagnose " + Quote(dir / "old.json") + " " + Quote(dir / "data.csv") + " --json",
               dir.path());
  BOOST_TEST_REQUIRE(diagnose.exit_code == 0, diagnose.err);
  LoopResult result;
  result.diagnosis = nlohmann::json::parse(diagnose.out);
  result.first = FirstFor(result.diagnosis, state);
  if (!refit) return result;
  BOOST_TEST_REQUIRE(result.diagnosis.at("fit_command").is_string());
  const std::string command = result.diagnosis["fit_command"].get<std::string>();
  // The printed command names the program as it was invoked and runs as printed.
  BOOST_TEST_REQUIRE(command.rfind(SindyExe() + " fit ", 0) == 0u, command);
  const auto refitted = RunCommand(command, dir.path());
  BOOST_TEST_REQUIRE(refitted.exit_code == 0, refitted.err);
  const std::string new_model = result.diagnosis.at("refit_output").get<std::string>();
  const auto compare =
      RunSindy("compare " + Quote(new_model) + " " + Quote(dir / "data.csv") + " --baseline " +
                   Quote(dir / "old.json") + " --json " + compare_options,
               dir.path());
  BOOST_TEST_REQUIRE(compare.exit_code == 0, compare.err);
  const nlohmann::json doc = nlohmann::json::parse(compare.out);
  result.new_rmse = doc["states"][state]["simulation"]["rmse"].get<double>();
  result.old_rmse = doc["baseline"]["states"][state]["simulation"]["rmse"].get<double>();
  result.refit = sysid::SparseModel::Load(new_model);
  return result;
}

double Coefficient(const sysid::SparseModel& model, const std::string& state,
                   const std::string& term) {
  const int j = model.library().IndexOf(term);
  const auto it = std::find(model.state_names().begin(), model.state_names().end(), state);
  BOOST_TEST_REQUIRE(j >= 0, term);
  return model.coefficients()(j, it - model.state_names().begin());
}

bool AnySignificant(const nlohmann::json& diagnosis) {
  for (const nlohmann::json& e : diagnosis.at("effects")) {
    if (e.at("significant").get<bool>()) return true;
  }
  return false;
}

const std::string kPendulumEnvFit =
    "--discrete --state theta,theta_dot --control torque --library poly:1 --term 'sin(theta)' "
    "--threshold 1e-5";

}  // namespace

namespace {

// The README's diagnosis section states these tests' numbers at the digits it prints; checked in
// optimised builds only (a sanitizer build's arithmetic may differ in the last digits).
const std::string kDiagnoseHeading = "## Where does a model fail";
void CheckReadme(const std::string& text) {
  if (!SINDY_UNDER_SANITIZERS) test_util::CheckReadmeText(kDiagnoseHeading, text);
}
// "−0.045000" as the README writes a negative number (U+2212).
std::string Signed(double value, int decimals) {
  const std::string digits = test_util::Fixed(std::abs(value), decimals);
  return value < 0.0 ? "\u2212" + digits : digits;
}
// `value` to `digits` significant digits, trailing zeros kept ("0.281", "0.00030").
std::string Significant(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%#.*g", digits, value);
  return buffer;
}
// A ratio to 2 significant digits, without an exponent ("950", "12", "1.5").
std::string Ratio(double value) {
  const double rounded = std::stod(Significant(value, 2));
  return rounded >= 100.0 ? test_util::Fixed(rounded, 0) : Significant(value, 2);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(diagnose_cli)

// `--report .` in a user's working directory (inputs and other files in it) is refused before
// anything is written, for diagnose and compare alike; nothing in the directory changes.
BOOST_AUTO_TEST_CASE(a_report_into_the_working_directory_is_refused_and_nothing_is_touched) {
  const TempDir dir("diagnose_report_dot");
  envs::Effects effects;
  WriteText(dir / "data.csv", PendulumEnv(effects, 8, 30, 1).Csv());
  const auto fit = RunSindy("fit " + Quote(dir / "data.csv") + " " + kPendulumEnvFit + " -o " +
                                Quote(dir / "model.json"),
                            dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  WriteText(dir / "notes.txt", "mine\n");
  const std::string data = ReadText(dir / "data.csv");
  for (const std::string command : {"diagnose", "compare"}) {
    const auto result = RunCommand("cd " + Quote(dir.path()) + " && " + SindyExe() + " " +
                                       command + " model.json data.csv --report .",
                                   dir.path());
    BOOST_TEST(result.exit_code == 2, command << ": " << result.err);
    BOOST_TEST(Contains(result.err, "not a sindy report"));
    BOOST_TEST(ReadText(dir / "data.csv") == data);
    BOOST_TEST(ReadText(dir / "notes.txt") == "mine\n");
  }
  // Into a new directory, twice: the second run replaces the first's files only.
  const auto first = RunSindy("diagnose " + Quote(dir / "model.json") + " " +
                                  Quote(dir / "data.csv") + " --report " + Quote(dir / "rep"),
                              dir.path());
  BOOST_TEST_REQUIRE(first.exit_code == 0, first.err);
  WriteText(dir / "rep" / "keep.txt", "mine\n");
  const auto second = RunSindy("diagnose " + Quote(dir / "model.json") + " " +
                                   Quote(dir / "data.csv") + " --report " + Quote(dir / "rep"),
                               dir.path());
  BOOST_TEST_REQUIRE(second.exit_code == 0, second.err);
  BOOST_TEST(ReadText(dir / "rep" / "keep.txt") == "mine\n");
  BOOST_TEST(std::filesystem::exists(dir / "rep" / "report.md"));
}

// The printed refit command runs as printed when the paths need quoting (a blank, a quote and a
// dollar sign in the directory name): RunLoop runs it through /bin/sh exactly as printed.
BOOST_AUTO_TEST_CASE(the_printed_refit_command_runs_as_printed_from_an_awkward_directory) {
  const TempDir dir("diagnose dir's $HOME");
  envs::Effects effects;
  effects.coulomb = 0.3;
  const LoopResult loop = RunLoop(dir, PendulumEnv(effects, 8, 100, 2), kPendulumEnvFit, "theta_dot");
  BOOST_TEST(loop.first.at("term") == "sign(theta_dot)");
  BOOST_TEST(loop.new_rmse < loop.old_rmse);
  const std::string command = loop.diagnosis.at("fit_command").get<std::string>();
  BOOST_TEST(Contains(command, "diagnose dir'\\''s $HOME"), command);
}

// The env's pendulum with Coulomb friction 0.3 N·m; its exact discrete model (envs TrueModel)
// gives the coefficient of sign(theta_dot) in the velocity equation: −dt·3·0.3 = −0.045.
BOOST_AUTO_TEST_CASE(finds_coulomb_friction_in_the_pendulum_env) {
  const TempDir dir("diagnose_coulomb_env");
  envs::Effects effects;
  effects.coulomb = 0.3;
  const Recording rec = PendulumEnv(effects, 8, 100, 2);
  const LoopResult loop = RunLoop(dir, rec, kPendulumEnvFit, "theta_dot");
  BOOST_TEST(loop.first.at("effect") == "coulomb");
  BOOST_TEST(loop.first.at("term") == "sign(theta_dot)");
  BOOST_TEST(loop.first.at("significant").get<bool>());
  double truth = 0.0;
  for (const envs::TrueTerm& t : envs::MakeEnv("pendulum", effects)->task().TrueModel(effects)) {
    if (t.state == "theta_dot" && t.term == "sign(theta_dot)") truth = t.coefficient;
  }
  BOOST_TEST_REQUIRE(truth == -0.045, boost::test_tools::tolerance(1e-12));
  const double recovered = Coefficient(*loop.refit, "theta_dot", "sign(theta_dot)");
  BOOST_TEST_MESSAGE("pendulum env coulomb: free-run RMSE "
                     << loop.old_rmse << " -> " << loop.new_rmse << ", coefficient " << recovered
                     << " (truth " << truth << ")");
  // The bar: 5x better free run and the coefficient within 2%.
  BOOST_TEST(loop.old_rmse > 5.0 * loop.new_rmse);
  BOOST_TEST(std::abs(recovered - truth) < 0.02 * std::abs(truth));
  CheckReadme("is ranked first and comes back as " + Signed(recovered, 6) + " against the env's exact " +
              Signed(truth, 3));
}

// An actuator that acts one or two samples late: the delay candidate with that lag ranks first.
BOOST_AUTO_TEST_CASE(finds_an_input_delay_with_the_right_lag) {
  for (int delay : {1, 2}) {
    const TempDir dir("diagnose_delay");
    const Recording rec = PendulumEnv({}, 8, 100, 2, delay);
    const LoopResult loop = RunLoop(dir, rec, kPendulumEnvFit, "theta_dot", /*refit=*/false);
    BOOST_TEST_MESSAGE("delay " << delay << ": first " << loop.first.dump());
    BOOST_TEST(loop.first.at("effect") == "delay");
    BOOST_TEST(loop.first.at("lag").get<int>() == delay);
    BOOST_TEST(loop.first.at("significant").get<bool>());
  }
}

// The exact library on the env without effects: no false alarm on clean data, nor with 1%
// measurement noise.
BOOST_AUTO_TEST_CASE(reports_nothing_significant_without_a_hidden_effect) {
  for (double noise : {0.0, 0.01}) {
    const TempDir dir("diagnose_none");
    Recording rec = PendulumEnv({}, 8, 100, 2);
    if (noise > 0.0) AddNoise(rec, 2, noise, 11);
    const LoopResult loop = RunLoop(dir, rec, kPendulumEnvFit, "theta_dot", /*refit=*/false);
    BOOST_TEST_MESSAGE("no effect, noise " << noise << ": first " << loop.first.dump());
    BOOST_TEST(!AnySignificant(loop.diagnosis));
    BOOST_TEST(loop.diagnosis.at("fit_command").is_null());
  }
}

// An independent continuous-time pendulum with Coulomb friction, integrated by CVODE, fitted
// with fd4 derivatives and refined by multiple shooting (the derivative targets smear the jump of
// sign(omega) over the stencil, which biases the plain STLSQ coefficient by ~2.5%; the refined one
// is fitted to the trajectories themselves).
BOOST_AUTO_TEST_CASE(finds_coulomb_friction_in_a_cvode_pendulum) {
  const TempDir dir("diagnose_coulomb_cvode");
  const LoopResult loop = RunLoop(
      dir, CoulombPendulum(),
      "--state theta,omega --control u --library poly:1 --term 'sin(theta)' --derivative fd4 "
      "--threshold 1e-3 --refine --refine-hold linear",
      "omega", true, "--hold linear");
  BOOST_TEST(loop.first.at("effect") == "coulomb");
  BOOST_TEST(loop.first.at("term") == "sign(omega)");
  const double recovered = Coefficient(*loop.refit, "omega", "sign(omega)");
  BOOST_TEST_MESSAGE("cvode pendulum coulomb: free-run RMSE "
                     << loop.old_rmse << " -> " << loop.new_rmse << ", coefficient " << recovered);
  BOOST_TEST(loop.old_rmse > 5.0 * loop.new_rmse);
  BOOST_TEST(std::abs(recovered + kPendulumFriction) < 0.02 * kPendulumFriction);
  CheckReadme("the free-run RMSE falls " + Ratio(loop.old_rmse / loop.new_rmse) + "\u00D7 (" +
              Significant(loop.old_rmse, 3) + " to " + Significant(loop.new_rmse, 2) +
              ") and the friction coefficient is within " +
              Significant(100.0 * std::abs(recovered + kPendulumFriction) / kPendulumFriction, 1) +
              "%");
}

// A cart with quadratic drag: drag ranks first, the free run improves 5x, c within 2%.
BOOST_AUTO_TEST_CASE(finds_quadratic_drag_on_a_cart) {
  const TempDir dir("diagnose_drag");
  const LoopResult loop =
      RunLoop(dir, DragCart(),
              "--state x,v --control u --library poly:1 --derivative fd4 --threshold 1e-3 --refine "
              "--refine-hold linear",
              "v", true, "--hold linear");
  BOOST_TEST(loop.first.at("effect") == "drag");
  BOOST_TEST(loop.first.at("term") == "v*abs(v)");
  const double recovered = Coefficient(*loop.refit, "v", "v*abs(v)");
  BOOST_TEST_MESSAGE("cart drag: free-run RMSE " << loop.old_rmse << " -> " << loop.new_rmse
                                                 << ", coefficient " << recovered);
  BOOST_TEST(loop.old_rmse > 5.0 * loop.new_rmse);
  BOOST_TEST(std::abs(recovered + kCartDrag) < 0.02 * kCartDrag);
  CheckReadme("quadratic drag on a cart is ranked first (" + Signed(recovered, 6) + " for " +
              Signed(-kCartDrag, 1) + ")");
}

// Both continuous systems with 1% measurement noise and Savitzky-Golay derivatives: the effect
// still ranks first.
BOOST_AUTO_TEST_CASE(still_ranks_the_effect_first_with_one_percent_noise) {
  {
    const TempDir dir("diagnose_noisy_pendulum");
    Recording rec = CoulombPendulum();
    AddNoise(rec, 2, 0.01, 5);
    const LoopResult loop =
        RunLoop(dir, rec,
                "--state theta,omega --control u --library poly:1 --term 'sin(theta)' "
                "--derivative savgol:21:3 --threshold 1e-3",
                "omega", /*refit=*/false);
    BOOST_TEST_MESSAGE("noisy pendulum: first " << loop.first.dump());
    BOOST_TEST(loop.first.at("effect") == "coulomb");
    BOOST_TEST(loop.first.at("significant").get<bool>());
  }
  {
    const TempDir dir("diagnose_noisy_cart");
    Recording rec = DragCart();
    AddNoise(rec, 2, 0.01, 6);
    const LoopResult loop = RunLoop(
        dir, rec,
        "--state x,v --control u --library poly:1 --derivative savgol:21:3 --threshold 1e-3", "v",
        /*refit=*/false);
    BOOST_TEST_MESSAGE("noisy cart: first " << loop.first.dump());
    BOOST_TEST(loop.first.at("effect") == "drag");
    BOOST_TEST(loop.first.at("significant").get<bool>());
  }
}

// The text report names the worst bin and the refit command; --report writes report.md with the
// residual data before and after; bad options exit 2 naming the option.
BOOST_AUTO_TEST_CASE(text_report_directory_and_bad_input) {
  const TempDir dir("diagnose_report");
  envs::Effects effects;
  effects.coulomb = 0.3;
  WriteText(dir / "data.csv", PendulumEnv(effects, 4, 100, 2).Csv());
  const auto fit = RunSindy(
      "fit " + Quote(dir / "data.csv") + " " + kPendulumEnvFit + " -o " + Quote(dir / "old.json"),
      dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const std::string base = "diagnose " + Quote(dir / "old.json") + " " + Quote(dir / "data.csv");
  const auto text = RunSindy(base + " --report " + Quote(dir / "rep"), dir.path());
  BOOST_TEST_REQUIRE(text.exit_code == 0, text.err);
  BOOST_TEST(text.out.find("theta_dot equation: error ") != std::string::npos, text.out);
  BOOST_TEST(text.out.find("Most likely missing: Coulomb friction in theta_dot") !=
                 std::string::npos,
             text.out);
  BOOST_TEST(text.out.find("--term 'sign(theta_dot)'") != std::string::npos);
  const std::string md = test_util::ReadText(dir / "rep" / "report.md");
  BOOST_TEST(md.find("before and after adding `sign(theta_dot)`") != std::string::npos);
  const std::string csv = test_util::ReadText(dir / "rep" / "residuals.csv");
  BOOST_TEST(csv.rfind("time,episode,theta_dot,residual_before,residual_after\n", 0) == 0u);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {" --criterion aic", "--criterion 'aic': expected bic or aicc"},
      {" --residual smooth", "--residual 'smooth'"},
      {" --bins 0", "ResidualOptions::num_bins = 0"},
      {" --term 'sin(q)'", "uses 'q'"},
      {" --term 'x+'", "--term: cannot parse term 'x+'"},
  };
  for (const auto& [options, message] : bad) {
    const auto run = RunSindy(base + options, dir.path());
    BOOST_TEST(run.exit_code == 2, options);
    BOOST_TEST(run.err.find(message) != std::string::npos, options << ": " << run.err);
  }
}

// Real data: the Silverbox (Wigren & Schoukens 2013) fitted with a linear spring and refined. At
// 610 Hz the fd4 derivative targets are biased by the band-limited input, so the diagnosis takes
// the one-step prediction residual (auto picks it: its relative error is the smaller); it must
// point to the cubic stiffness of the spring, and the free-run test RMSE must fall (7.0 mV ->
// 0.92 mV when measured; the bar is 5x).
BOOST_AUTO_TEST_CASE(points_to_the_cubic_stiffness_of_the_silverbox) {
  const std::string shared = SINDY_DOCS_DIR;
  const std::string train = shared + "/data/Silverbox_train_multisine.csv";
  const std::string test = shared + "/data/Silverbox_test_multisine.csv";
  const TempDir dir("diagnose_silverbox");
  const auto fit = RunSindy(
      "fit '" + train +
          "' --time t_s --state V2_V,ydot --control V1_V --derive 'ydot=d(V2_V)' "
          "--derivative fd4 --library poly:1 --normalize --threshold 0.01 --refine --refine-hold "
          "linear --refine-segment 50 -o " +
          Quote(dir / "linear.json"),
      dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const auto diagnose =
      RunSindy("diagnose " + Quote(dir / "linear.json") + " '" + train + "' --hold linear --json",
               dir.path());
  BOOST_TEST_REQUIRE(diagnose.exit_code == 0, diagnose.err);
  const nlohmann::json doc = nlohmann::json::parse(diagnose.out);
  BOOST_TEST(doc.at("residual") == "one-step");
  const nlohmann::json first = FirstFor(doc, "ydot");
  BOOST_TEST_MESSAGE("silverbox: first " << first.dump());
  BOOST_TEST(first.at("effect") == "stiffness");
  BOOST_TEST(first.at("term") == "V2_V^3");
  BOOST_TEST(first.at("significant").get<bool>());
  const std::string command = doc.at("fit_command").get<std::string>();
  const auto refit = RunCommand(command, dir.path());
  BOOST_TEST_REQUIRE(refit.exit_code == 0, refit.err);
  const auto compare =
      RunSindy("compare '" + doc.at("refit_output").get<std::string>() + "' '" + test +
                   "' --baseline " + Quote(dir / "linear.json") + " --hold linear --skip 50 --json",
               dir.path());
  BOOST_TEST_REQUIRE(compare.exit_code == 0, compare.err);
  const nlohmann::json cmp = nlohmann::json::parse(compare.out);
  const double after = cmp["states"]["V2_V"]["simulation"]["rmse"].get<double>();
  const double before = cmp["baseline"]["states"]["V2_V"]["simulation"]["rmse"].get<double>();
  BOOST_TEST_MESSAGE("silverbox free-run test RMSE " << before << " V -> " << after << " V");
  BOOST_TEST(before > 5.0 * after);
}

// A hidden bump no catalogue effect or tried form captures: v' = −x − 0.3 v + u + 0.8
// exp(−(x/0.1)²). The report says the residual is structured but unexplained, names x, and gives
// forms to try next as --term options; the JSON lists them.
BOOST_AUTO_TEST_CASE(an_unexplained_residual_gets_forms_to_try) {
  const TempDir dir("diagnose_unexplained");
  const Recording rec = Continuous(
      {"x", "v", "u"}, Eigen::Vector2d(-0.4, 0.0), 0.01, 3001,
      [](double t) { return 0.8 * std::sin(0.9 * t) + 0.4 * std::sin(2.3 * t + 0.7); },
      [](const Eigen::VectorXd& x, double u, Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -x[0] - 0.3 * x[1] + u + 0.8 * std::exp(-(x[0] / 0.1) * (x[0] / 0.1));
      });
  const LoopResult loop = RunLoop(dir, rec, "--state x,v --control u --library poly:1 "
                                            "--derivative fd4 --threshold 1e-3",
                                  "v", /*refit=*/false);
  const nlohmann::json& unexplained = loop.diagnosis.at("unexplained");
  BOOST_TEST_REQUIRE(unexplained.size() == 1u, loop.diagnosis.dump());
  BOOST_TEST(unexplained[0].at("state") == "v");
  const std::vector<std::string> suggested = unexplained[0].at("suggested");
  BOOST_TEST_REQUIRE(!suggested.empty());
  const auto text = RunSindy("diagnose " + Quote(dir / "old.json") + " " + Quote(dir / "data.csv"),
                             dir.path());
  BOOST_TEST_REQUIRE(text.exit_code == 0, text.err);
  BOOST_TEST(Contains(text.out, "v equation: the residual is structured but unexplained"));
  BOOST_TEST(Contains(text.out, "for instance --term '" + suggested.front() + "'"));
}

BOOST_AUTO_TEST_SUITE_END()
