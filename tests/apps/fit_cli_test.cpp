// End-to-end tests of `sindy fit`, `sindy predict` and `sindy simulate` (docs/CLI.md):
// exit codes, messages that name the place, atomic outputs, and model files that reproduce the fit.
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <array>
#include <random>
#include <sstream>

#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "test_util.hpp"

using test_util::RunSindy;
using test_util::TempDir;
using test_util::WriteText;

namespace {

// A damped oscillator under a force, x' = v, v' = -4x - 0.5v + 2u, integrated by many RK4
// sub-steps (h = dt/100: local error ~h⁵, far below every tolerance below). With `hold`, u is held
// over each sample (zero-order hold, as `sindy simulate` applies it) and the columns dx, dv hold
// the exact right-hand side at each sample; otherwise u(t) = sin(1.3 t) varies continuously.
std::string OscillatorCsv(int rows, double dt, bool hold = false) {
  std::ostringstream csv;
  csv << "t,x,v,u" << (hold ? ",dx,dv" : "") << "\n";
  double x = 1.0, v = 0.0;
  auto f = [](double x, double v, double u, double& dx, double& dv) {
    dx = v;
    dv = -4.0 * x - 0.5 * v + 2.0 * u;
  };
  for (int k = 0; k < rows; ++k) {
    const double t = k * dt;
    const double u = std::sin(1.3 * t);
    csv << sysid::FormatDouble(t) << ',' << sysid::FormatDouble(x) << ',' << sysid::FormatDouble(v)
        << ',' << sysid::FormatDouble(u);
    if (hold) {
      double dx, dv;
      f(x, v, u, dx, dv);
      csv << ',' << sysid::FormatDouble(dx) << ',' << sysid::FormatDouble(dv);
    }
    csv << '\n';
    const int sub = 100;
    const double h = dt / sub;
    for (int s = 0; s < sub; ++s) {
      const double tt = t + s * h;
      double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
      const auto input = [&](double time) { return hold ? u : std::sin(1.3 * time); };
      f(x, v, input(tt), k1x, k1v);
      f(x + h / 2 * k1x, v + h / 2 * k1v, input(tt + h / 2), k2x, k2v);
      f(x + h / 2 * k2x, v + h / 2 * k2v, input(tt + h / 2), k3x, k3v);
      f(x + h * k3x, v + h * k3v, input(tt + h), k4x, k4v);
      x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
      v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
  }
  return csv.str();
}

// OscillatorCsv's rows with Gaussian noise of `level` times each state's standard deviation on x
// and v (seeded); t and u stay exact.
std::string NoisyOscillatorCsv(int rows, double dt, double level, unsigned seed) {
  const std::string clean = OscillatorCsv(rows, dt);
  std::istringstream in(clean);
  std::string header;
  std::getline(in, header);
  std::vector<std::array<double, 4>> values;
  for (std::string line; std::getline(in, line);) {
    std::array<double, 4> row{};
    std::istringstream fields(line);
    for (double& value : row) {
      std::string field;
      std::getline(fields, field, ',');
      value = std::stod(field);
    }
    values.push_back(row);
  }
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int column : {1, 2}) {
    double mean = 0.0, squares = 0.0;
    for (const auto& row : values) mean += row[column];
    mean /= static_cast<double>(values.size());
    for (const auto& row : values) squares += (row[column] - mean) * (row[column] - mean);
    const double std = std::sqrt(squares / static_cast<double>(values.size()));
    for (auto& row : values) row[column] += level * std * normal(rng);
  }
  std::ostringstream out;
  out << header << '\n';
  for (const auto& row : values) {
    out << sysid::FormatDouble(row[0]) << ',' << sysid::FormatDouble(row[1]) << ','
        << sysid::FormatDouble(row[2]) << ',' << sysid::FormatDouble(row[3]) << '\n';
  }
  return out.str();
}

}  // namespace

BOOST_AUTO_TEST_SUITE(fit_cli)

// `--weak` on 5% noise: the report names the noise estimate and the test functions, the model
// file records the weak form, and the coefficients are those of the true system.
BOOST_AUTO_TEST_CASE(a_weak_fit_of_noisy_data_from_the_command_line) {
  TempDir dir;
  WriteText(dir / "data.csv", NoisyOscillatorCsv(4000, 0.01, 0.05, 3));
  const std::string data = "'" + (dir / "data.csv").string() + "'";
  const auto fit = RunSindy("fit " + data + " --state x,v --control u --library poly:2 --weak "
                            "--weak-hold linear --threshold 0.1 -o '" + (dir / "m.json").string() + "'",
                            dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  BOOST_TEST(fit.out.find("noise estimate") != std::string::npos, fit.out);
  BOOST_TEST(fit.out.find("weak form: ") != std::string::npos, fit.out);
  BOOST_TEST(fit.out.find("weak rows") != std::string::npos, fit.out);
  const sysid::SparseModel model = sysid::SparseModel::Load(dir / "m.json");
  // 40 s at 5% noise: the weak form's error is well under 1% of each coefficient (the forced
  // oscillator of docs/results/noise_robustness.md, 5 draws at 5%: at most 0.65%); 2% leaves
  // room for this draw (a smooth input here).
  const auto coefficient = [&](const std::string& term, int state) {
    return model.coefficients()(model.library().IndexOf(term), state);
  };
  BOOST_TEST(std::abs(coefficient("v", 0) - 1.0) < 0.02);
  BOOST_TEST(std::abs(coefficient("x", 1) + 4.0) < 0.08);
  BOOST_TEST(std::abs(coefficient("v", 1) + 0.5) < 0.01);
  BOOST_TEST(std::abs(coefficient("u", 1) - 2.0) < 0.04);
  BOOST_TEST(model.num_nonzero() == 4);
  BOOST_TEST(model.provenance().formulation == "weak");
  BOOST_REQUIRE(model.provenance().weak.has_value());
  BOOST_TEST(model.provenance().weak->radius > 0.0);
  BOOST_TEST(model.provenance().weak->hold == "linear");
  const auto meta = nlohmann::json::parse(model.metadata_json());
  // The printed estimate: 5% of v's spread, to the estimator's few % (4000 samples).
  BOOST_TEST(std::abs(meta["fit"]["noise"]["v"]["relative"].get<double>() / 0.05 - 1.0) < 0.1);
  BOOST_TEST(meta["fit"]["weak"]["test_functions"].size() == 1u);

  // The default differentiator on the clean recording: fd4, and the report says why.
  WriteText(dir / "clean.csv", OscillatorCsv(500, 0.01));
  const auto strong = RunSindy("fit '" + (dir / "clean.csv").string() +
                               "' --state x,v --control u --threshold 0.05", dir.path());
  BOOST_TEST_REQUIRE(strong.exit_code == 0, strong.err);
  BOOST_TEST(strong.out.find("derivative: fd4 (") != std::string::npos, strong.out);

  // Bad combinations are usage errors naming the option.
  const auto discrete = RunSindy("fit " + data + " --state x,v --control u --weak --discrete", dir.path());
  BOOST_TEST(discrete.exit_code == 2);
  BOOST_TEST(discrete.err.find("--weak") != std::string::npos, discrete.err);
  const auto radius = RunSindy("fit " + data + " --state x,v --weak-radius 0.5", dir.path());
  BOOST_TEST(radius.exit_code == 2);
  BOOST_TEST(radius.err.find("--weak-radius") != std::string::npos, radius.err);
  const auto subset = RunSindy("fit " + data + " --state x,v --method best-subset --threshold-noise 3",
                               dir.path());
  BOOST_TEST(subset.exit_code == 2);
  BOOST_TEST(subset.err.find("--threshold-noise") != std::string::npos, subset.err);
  const auto hold = RunSindy("fit " + data + " --state x,v --weak --weak-hold cubic", dir.path());
  BOOST_TEST(hold.exit_code == 2);
  BOOST_TEST(hold.err.find("--weak-hold") != std::string::npos, hold.err);
  // --help lists every derivative method and the weak form's options.
  const auto help = RunSindy("fit --help", dir.path());
  for (const char* word : {"auto", "fd2", "fd4", "savgol:WINDOW:ORDER", "--weak", "--weak-radius",
                           "--threshold-noise"}) {
    BOOST_TEST(help.out.find(word) != std::string::npos, word);
  }
}

// 100 steps of MountainCarContinuous-v0 with random actions: the paper's 18-term library is
// rank-deficient on them (numerical rank 10), so STLSQ is refused; best-subset selection fits
// only full-rank supports and recovers the exact map x' = x + v', v' = v + 0.0015 u − 0.0025
// cos 3x (docs/ENVS.md) to the paper's 4 decimals. The rank tolerance 1e-4 is the one
// `sindy validate` uses: supports with κ ≳ 1e4 amplify the float32 rounding of the actions.
BOOST_AUTO_TEST_CASE(best_subset_fits_the_mountaincar_map_from_100_steps_where_stlsq_cannot) {
  TempDir dir;
  const auto data = dir / "mc.csv";
  BOOST_TEST_REQUIRE(RunSindy("record --env mountaincar --steps 100 --seed 0 --policy random -o " +
                                  test_util::Quote(data),
                              dir.path())
                         .exit_code == 0);
  const std::string fit = "fit " + test_util::Quote(data) +
                          " --state position,velocity --control force --discrete "
                          "--library paper:mountaincar --threshold 0.0009";
  const auto stlsq = RunSindy(fit, dir.path());
  BOOST_TEST(stlsq.exit_code == 2);
  BOOST_TEST(test_util::Contains(stlsq.err, "rank-deficient"));
  const auto model_path = dir / "model.json";
  const auto subset = RunSindy(fit + " --method best-subset --rank-tolerance 1e-4 -o " +
                                   test_util::Quote(model_path),
                               dir.path());
  BOOST_TEST_REQUIRE(subset.exit_code == 0, subset.err);
  const sysid::SparseModel model = sysid::SparseModel::Load(model_path);
  const std::map<std::pair<std::string, std::string>, double> truth = {
      {{"position", "position"}, 1.0}, {{"position", "velocity"}, 1.0},
      {{"position", "cos(3*position)"}, -0.0025}, {{"position", "force"}, 0.0015},
      {{"velocity", "velocity"}, 1.0}, {{"velocity", "cos(3*position)"}, -0.0025},
      {{"velocity", "force"}, 0.0015}};
  const std::vector<std::string> terms = model.library().names();
  for (int k = 0; k < model.state_dim(); ++k) {
    for (std::size_t j = 0; j < terms.size(); ++j) {
      const auto it = truth.find({model.state_names()[k], terms[j]});
      const double expected = it == truth.end() ? 0.0 : it->second;
      const double got = model.coefficients()(static_cast<Eigen::Index>(j), k);
      BOOST_TEST(std::abs(got - expected) < 5e-5, model.state_names()[k] << ": " << terms[j]);
      BOOST_TEST((got == 0.0) == (expected == 0.0), "support: " << terms[j]);
    }
  }
  // The method is in the model file; the ensemble cannot bag it.
  const auto file = nlohmann::json::parse(test_util::ReadText(model_path));
  BOOST_TEST(file.at("provenance").at("method") == "best-subset");
  BOOST_TEST(RunSindy(fit + " --method best-subset --ensemble 5", dir.path()).exit_code == 2);
  BOOST_TEST(RunSindy(fit + " --method lasso", dir.path()).exit_code == 2);
}

BOOST_AUTO_TEST_CASE(fit_prints_equations_and_writes_a_model_that_predicts_identically) {
  TempDir dir;
  WriteText(dir / "data.csv", OscillatorCsv(2000, 0.01));
  const auto fit = RunSindy("fit '" + (dir / "data.csv").string() +
                                "' --state x,v --control u --library poly:2 --derivative fd4 "
                                "--threshold 0.05 -o '" + (dir / "m.json").string() + "'",
                            dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  BOOST_TEST(fit.out.find("x' = v") != std::string::npos, fit.out);
  BOOST_TEST(fit.out.find("v' = -4 x - 0.5 v + 2 u") != std::string::npos, fit.out);
  const sysid::SparseModel model = sysid::SparseModel::Load(dir / "m.json");
  // fd4 at h = 0.01 on a signal with |x⁽⁵⁾| ~ 40: derivative error ~ 1e-8, so coefficients to 1e-5.
  BOOST_TEST(std::abs(model.coefficients()(model.library().IndexOf("x"), 1) + 4.0) < 1e-5);

  // predict on two points equals the model's own evaluation to the last bit.
  WriteText(dir / "points.csv", "x,v,u\n0.5,-0.25,1\n-1.5,2,0.125\n");
  const auto predict = RunSindy("predict '" + (dir / "m.json").string() + "' '" +
                                    (dir / "points.csv").string() + "' -o '" +
                                    (dir / "pred.csv").string() + "'",
                                dir.path());
  BOOST_TEST_REQUIRE(predict.exit_code == 0, predict.err);
  const sysid::Table pred = sysid::ReadCsv(dir / "pred.csv");
  BOOST_TEST(pred.names == (std::vector<std::string>{"x", "v"}), boost::test_tools::per_element());
  const double points[2][3] = {{0.5, -0.25, 1}, {-1.5, 2, 0.125}};
  for (int r = 0; r < 2; ++r) {
    double out[2];
    model.Evaluate(points[r], points[r] + 2, out);
    BOOST_TEST(pred.values(r, 0) == out[0]);
    BOOST_TEST(pred.values(r, 1) == out[1]);
  }
}

BOOST_AUTO_TEST_CASE(fit_json_has_the_model_and_the_metrics) {
  TempDir dir;
  WriteText(dir / "data.csv", OscillatorCsv(500, 0.01));
  const auto fit = RunSindy("fit '" + (dir / "data.csv").string() +
                                "' --state x,v --control u --derivative fd4 --threshold 0.05 --json",
                            dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const auto doc = nlohmann::json::parse(fit.out);
  BOOST_TEST(doc["format"] == "sindy-model");
  BOOST_TEST(doc["coefficients"].size() == 2u);
  BOOST_TEST(doc["fit"]["r_squared"]["v"].get<double>() > 0.999999);
  BOOST_TEST(doc["equations"].size() == 2u);
}

BOOST_AUTO_TEST_CASE(simulate_from_data_follows_the_measurements) {
  TempDir dir;
  // Held controls and exact derivative columns: the fit is exact to rounding, so the free run
  // differs from the data only by the integrators' errors. CVODE's global error over 1000
  // restarts is ~100x its local tolerance (measured 4e-6 at rtol 1e-8), so rtol 1e-10 is used
  // and 1e-6 bounds the free-run difference, for the default integrator (ERK here, whose error is
  // smaller) as for CVODE BDF.
  WriteText(dir / "data.csv", OscillatorCsv(1000, 0.01, /*hold=*/true));
  const auto fit = RunSindy("fit '" + (dir / "data.csv").string() +
                                "' --state x,v --control u --derivative-columns dx,dv "
                                "--threshold 0.05 -o '" +
                                (dir / "m.json").string() + "'",
                            dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const auto sim = RunSindy("simulate '" + (dir / "m.json").string() + "' --from '" +
                                (dir / "data.csv").string() + "' --rtol 1e-10 --atol 1e-12 -o '" +
                                (dir / "sim.csv").string() + "'",
                            dir.path());
  BOOST_TEST_REQUIRE(sim.exit_code == 0, sim.err);
  const sysid::Table simulated = sysid::ReadCsv(dir / "sim.csv");
  const sysid::Table measured = sysid::ParseCsv(OscillatorCsv(1000, 0.01, true), "data");
  BOOST_TEST(simulated.num_rows() == 1000);
  double worst = 0.0;
  for (long r = 0; r < 1000; ++r) {
    worst = std::max(worst, std::abs(simulated.values(r, 1) - measured.values(r, 1)));
  }
  BOOST_TEST(worst < 1e-6);
}

// The integrator of every run and why: in the summary ("integrator: erk (auto: ...)") and in the
// JSON ("method", "runs"). --method keeps bdf and adams (CVODE, as before) and adds erk and auto.
BOOST_AUTO_TEST_CASE(simulate_names_the_integrator_it_used) {
  TempDir dir;
  // x' = v, v' = −4x − 0.5v + 2u (eigenvalues −0.25 ± 1.98i 1/s): not stiff.
  WriteText(dir / "m.json", R"({"format": "sindy-model", "version": 1, "time": "continuous",
    "dt": 0.01, "state": ["x", "v"], "control": [], "terms": ["x", "v"],
    "coefficients": [[0, 1], [-4, -0.5]]})");
  const std::string model = "simulate '" + (dir / "m.json").string() + "' --x0 1,0 --t-end 2 ";
  const auto text = RunSindy(model + "-o '" + (dir / "sim.csv").string() + "'", dir.path());
  BOOST_TEST_REQUIRE(text.exit_code == 0, text.err);
  BOOST_TEST(text.out.find("integrator: erk (auto: not stiff at t = 0: stiffness index") == 0,
             text.out);
  const std::map<std::string, std::string> expected = {
      {"auto", "erk"}, {"erk", "erk"}, {"bdf", "bdf"}, {"adams", "adams"}};
  std::map<std::string, nlohmann::json> rows;
  for (const auto& [option, method] : expected) {
    const auto run = RunSindy(model + "--method " + option + " --json", dir.path());
    BOOST_TEST_REQUIRE(run.exit_code == 0, run.err);
    const auto doc = nlohmann::json::parse(run.out);
    BOOST_TEST(doc.at("method").get<std::string>() == method, option);
    const nlohmann::json& info = doc.at("runs").at(0);
    BOOST_TEST(info.at("method").get<std::string>() == method, option);
    BOOST_TEST((info.at("method_reason").get<std::string>() == "requested") == (option != "auto"));
    BOOST_TEST(info.at("status").get<std::string>() == "success");
    BOOST_TEST(info.at("steps").get<long>() > 0);
    BOOST_TEST(info.at("rhs_evaluations").get<long>() > 0);
    rows[option] = doc.at("rows");
  }
  // Four integrators, one solution: at rtol 1e-8 over 2 s they agree to ~1e-7 (|x| <= 1).
  for (const char* option : {"erk", "bdf", "adams"}) {
    for (std::size_t r = 0; r < rows["auto"].size(); ++r) {
      BOOST_TEST(std::abs(rows[option][r][1].get<double>() - rows["auto"][r][1].get<double>()) <
                 1e-6);
    }
  }
  const auto bad = RunSindy(model + "--method rk45", dir.path());
  BOOST_TEST(bad.exit_code == 2);
  BOOST_TEST(bad.err.find("--method 'rk45': expected auto, erk, bdf or adams") != std::string::npos,
             bad.err);

  // A stiff model (eigenvalues −1 and −1e5 1/s, sampled at 0.01 s): auto takes CVODE's BDF.
  WriteText(dir / "stiff.json", R"({"format": "sindy-model", "version": 1, "time": "continuous",
    "dt": 0.01, "state": ["a", "b"], "control": [], "terms": ["a", "b"],
    "coefficients": [[-1, 0], [100000, -100000]]})");
  const auto stiff = RunSindy("simulate '" + (dir / "stiff.json").string() +
                                  "' --x0 1,0 --t-end 1 --json",
                              dir.path());
  BOOST_TEST_REQUIRE(stiff.exit_code == 0, stiff.err);
  const auto stiff_doc = nlohmann::json::parse(stiff.out);
  BOOST_TEST(stiff_doc.at("method").get<std::string>() == "bdf");
  const std::string reason = stiff_doc["runs"][0]["method_reason"].get<std::string>();
  BOOST_TEST(reason.find("auto: stiff at t = 0: stiffness index 303 > 10") == 0, reason);
}

BOOST_AUTO_TEST_CASE(simulate_reports_a_blow_up_with_the_time_and_keeps_the_samples) {
  TempDir dir;
  // x' = x²  from x0 = 1 blows up at t = 1.
  WriteText(dir / "m.json", R"({"format": "sindy-model", "version": 1, "time": "continuous",
    "dt": 0.01, "state": ["x"], "control": [], "terms": ["x^2"], "coefficients": [[1.0]]})");
  const auto sim = RunSindy("simulate '" + (dir / "m.json").string() +
                                "' --x0 1 --t-end 2 --dt 0.01 -o '" + (dir / "sim.csv").string() + "'",
                            dir.path());
  BOOST_TEST(sim.exit_code == 1);
  BOOST_TEST(sim.err.find("stopped at t = ") != std::string::npos, sim.err);
  // A failed run writes its partial result beside the output, named so.
  const sysid::Table partial = sysid::ReadCsv(dir / "sim.partial.csv");
  // Samples up to (not past) the singularity were computed: t < 1 for all, and most of them.
  BOOST_TEST(partial.num_rows() > 90);
  BOOST_TEST(partial.values(partial.num_rows() - 1, 0) < 1.0);
}

BOOST_AUTO_TEST_CASE(discrete_fit_and_simulate_round_trip) {
  TempDir dir;
  std::ostringstream csv;
  csv << "step,t,x,v,f\n";
  double x = 0.1, v = 0.0, x_last = 0.0;
  for (int k = 0; k < 60; ++k) {
    x_last = x;
    const double f = std::cos(0.7 * k);
    csv << k << ',' << sysid::FormatDouble(0.05 * k) << ',' << sysid::FormatDouble(x) << ','
        << sysid::FormatDouble(v) << ',' << sysid::FormatDouble(f) << '\n';
    v = v + 0.05 * f;
    x = x + 0.05 * v;
  }
  WriteText(dir / "d.csv", csv.str());
  const auto fit = RunSindy("fit '" + (dir / "d.csv").string() +
                                "' --state x,v --control f --discrete --library poly:1 "
                                "--threshold 0.001 -o '" + (dir / "m.json").string() + "'",
                            dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  BOOST_TEST(fit.out.find("v[k+1] = v + 0.05 f") != std::string::npos, fit.out);
  BOOST_TEST(fit.out.find("x[k+1] = x + 0.05 v + 0.0025 f") != std::string::npos, fit.out);
  const auto sim = RunSindy("simulate '" + (dir / "m.json").string() + "' --from '" +
                                (dir / "d.csv").string() + "' --json",
                            dir.path());
  BOOST_TEST_REQUIRE(sim.exit_code == 0, sim.err);
  const auto doc = nlohmann::json::parse(sim.out);
  BOOST_TEST(doc["rows"].size() == 60u);
  // The fitted map is exact to rounding; 59 iterations keep it within 1e-12 of the data.
  BOOST_TEST(std::abs(doc["rows"][59][1].get<double>() - x_last) < 1e-12);
}

BOOST_AUTO_TEST_CASE(bad_input_exits_2_and_names_the_place) {
  TempDir dir;
  struct Case {
    const char* name;
    std::string csv;
    std::string args;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"missing column", "t,x\n0,1\n1,2\n2,3\n", "--state x,v", "no column 'v'"},
      {"non-number", "t,x\n0,1\n1,abc\n2,3\n", "--state x", ":3:3: "},
      {"nan", "t,x\n0,1\n1,nan\n2,3\n", "--state x", ":3:3: "},
      {"inf", "t,x\n0,1\n1,2\n2,-inf\n", "--state x", ":4:3: "},
      {"ragged row", "t,x\n0,1\n1,2,3\n2,3\n", "--state x", ":3:"},
      {"time backwards", "t,x\n0,1\n1,2\n0.5,3\n", "--state x", ":4:1: "},
      {"short episode", "t,x\n0,1\n1,2\n", "--state x --derivative savgol:9:3", "needs at least 9"},
      {"constant column", "t,x,c\n0,1,2\n1,2,2\n2,4,2\n3,8,2\n4,16,2\n", "--state x --control c --library poly:1",
       "collinear"},
      {"bad library", "t,x\n0,1\n1,2\n2,3\n", "--state x --library poly:two", "--library 'poly:two'"},
      {"negative threshold", "t,x\n0,1\n1,2\n2,3\n", "--state x --threshold -1", "threshold"},
      {"even window", "t,x\n0,1\n1,2\n2,3\n", "--state x --derivative savgol:8:3", "window"},
      {"bad term", "t,x\n0,1\n1,2\n2,3\n", "--state x --term 'sin(x'", "--term"},
  };
  for (const Case& c : cases) {
    BOOST_TEST_CONTEXT(c.name) {
      WriteText(dir / "bad.csv", c.csv);
      const auto r = RunSindy("fit '" + (dir / "bad.csv").string() + "' " + c.args + " -o '" +
                                  (dir / "out.json").string() + "'",
                              dir.path());
      BOOST_TEST(r.exit_code == 2);
      BOOST_TEST(r.err.find(c.expected) != std::string::npos, r.err);
      BOOST_TEST(!std::filesystem::exists(dir / "out.json"));
    }
  }
  // An unwritable output leaves no file and exits 2 (the parent of the path is a regular file).
  WriteText(dir / "data.csv", OscillatorCsv(500, 0.01));
  const auto r = RunSindy("fit '" + (dir / "data.csv").string() +
                              "' --state x,v --control u --library poly:1 -o '" +
                              (dir / "data.csv").string() + "/m.json'",
                          dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(r.err.find("m.json") != std::string::npos, r.err);
  // Unknown option: CLI11 names it.
  const auto u = RunSindy("fit '" + (dir / "data.csv").string() + "' --state x --bogus", dir.path());
  BOOST_TEST(u.exit_code == 2);
  BOOST_TEST(u.err.find("--bogus") != std::string::npos, u.err);
  // --help exits 0.
  BOOST_TEST(RunSindy("fit --help", dir.path()).exit_code == 0);
}

BOOST_AUTO_TEST_SUITE_END()
