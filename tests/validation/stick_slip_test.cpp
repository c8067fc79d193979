// Tests of validation/stick_slip.hpp and of the loop fit -> compare -> diagnose -> refit on its
// data (a simulated 1 kHz drive with Coulomb friction, a quantising encoder and timing jitter):
// the generator's physics and measurement effects, the identity x' = v kept exact and skipped by
// the diagnosis, Coulomb friction found, the refitted model with sign(v) compared without
// diverging (it used to stop with CV_TOO_MUCH_WORK), the automatic RK4 sub-steps, windows on
// several threads identical to one, declared roles and ties.

#include "validation/stick_slip.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>

#include "sysid/fit.hpp"
#include "sysid/pipeline.hpp"
#include "test_util.hpp"
#include "validation/compare.hpp"
#include "validation/diagnose.hpp"
#include "validation/prediction.hpp"

using test_util::MessageContains;

namespace {

// The drive's data with the velocity v derived from the quantised position (what `sindy fit
// --derive v=d(x)` adds), as a table, plus the provenance that records it.
struct Measured {
  sysid::Trajectory data;
  sysid::Provenance provenance;
};

Measured Measure(const validation::StickSlipOptions& options) {
  const sysid::Trajectory raw = validation::SimulateStickSlip(options);
  const sysid::Episode& e = raw.episodes.front();
  sysid::Table table;
  table.source = "drive.csv";
  table.names = {"t", "x", "F"};
  table.values.resize(e.num_samples(), 3);
  table.values << e.t, e.x, e.u;
  sysid::TrajectoryColumns layout;
  layout.time = "t";
  sysid::DerivativeOptions derivative;  // auto
  sysid::AddDerivedColumn(table, "v", "x", layout, derivative);
  layout.state = {"x", "v"};
  layout.control = {"F"};
  Measured m;
  m.data = sysid::MakeTrajectory(table, layout);
  m.provenance.derived_columns.push_back({"v", "x", sysid::ToString(derivative)});
  return m;
}

sysid::FitPipelineResult Fit(const Measured& m, std::vector<std::string> terms,
                             bool exclude_switching_rows = true) {
  sysid::FitPipelineOptions options;
  options.libraries = {"poly:1"};
  options.terms = std::move(terms);
  options.fit.exclude_switching_rows = exclude_switching_rows;
  return sysid::RunFitPipeline(m.data, options, m.provenance);
}

int Term(const sysid::SparseModel& model, const std::string& text) {
  return model.library().IndexOf(text);
}

// 5 s of the drive, measured, and the linear model fitted to it (the diagnosis cases' start).
struct LinearDrive {
  Measured measured;
  sysid::SparseModel model;
};
LinearDrive FitLinearDrive() {
  validation::StickSlipOptions options;
  options.duration = 5.0;
  Measured m = Measure(options);
  sysid::SparseModel model = Fit(m, {}).model;
  return {std::move(m), std::move(model)};
}

}  // namespace

BOOST_AUTO_TEST_SUITE(stick_slip)

BOOST_AUTO_TEST_CASE(the_drive_sticks_and_slips_and_is_measured_as_configured) {
  validation::StickSlipOptions options;
  options.duration = 5.0;
  Eigen::MatrixXd exact;
  const sysid::Trajectory data = validation::SimulateStickSlip(options, &exact);
  const sysid::Episode& e = data.episodes.front();
  BOOST_TEST(e.num_samples() == 5001);
  BOOST_TEST(data.state_names == std::vector<std::string>{"x"});
  BOOST_TEST(data.control_names == std::vector<std::string>{"F"});
  // Stuck samples (v exactly 0: the sliding state is projected onto v = 0 and v' = 0 there) and
  // slipping ones, both in good number (a third of the force levels are below the friction; the
  // mass must first stop, so about a tenth of the samples are stuck in these 5 s).
  long stuck = 0;
  for (Eigen::Index k = 1; k < exact.rows(); ++k) stuck += exact(k, 1) == 0.0;
  BOOST_TEST(stuck > 250);
  BOOST_TEST(stuck < exact.rows() - 250);
  // Stuck only while the force is below the friction level (the sliding condition).
  for (Eigen::Index k = 1; k + 1 < exact.rows(); ++k) {
    if (exact(k, 1) == 0.0 && exact(k + 1, 1) == 0.0) {
      BOOST_TEST(std::abs(e.u(k, 0)) <= options.coulomb + 1e-12);
    }
  }
  // Quantised to the encoder's step, within half a step of the truth.
  for (Eigen::Index k = 0; k < e.num_samples(); ++k) {
    const double steps = e.x(k, 0) / options.quantisation;
    BOOST_TEST(std::abs(steps - std::round(steps)) < 1e-6);
    BOOST_TEST(std::abs(e.x(k, 0) - exact(k, 0)) <= 0.5 * options.quantisation * (1 + 1e-9));
  }
  // Jittered times: increasing, off the grid by about jitter·Δt (the sample std of 5000 normal
  // draws is within 10% of σ).
  double sum = 0.0;
  for (Eigen::Index k = 1; k < e.num_samples(); ++k) {
    BOOST_TEST_REQUIRE(e.t[k] > e.t[k - 1]);
    const double error = e.t[k] - static_cast<double>(k) * 1e-3;
    sum += error * error;
  }
  const double sigma = std::sqrt(sum / static_cast<double>(e.num_samples() - 1));
  BOOST_TEST(std::abs(sigma / (options.jitter * 1e-3) - 1.0) < 0.1);
  // Seeded: the same seed gives the same data.
  const sysid::Trajectory again = validation::SimulateStickSlip(options);
  BOOST_TEST((again.episodes.front().x.array() == e.x.array()).all());
  options.mass = 0.0;
  BOOST_CHECK_EXCEPTION(validation::SimulateStickSlip(options), std::invalid_argument,
                        MessageContains("StickSlipOptions::mass = 0"));
}

BOOST_AUTO_TEST_CASE(the_loop_finds_coulomb_friction_and_compares_the_refit) {
  const Measured m = Measure({});
  // The linear model: x' = v is the identity of --derive, exactly, never thresholded.
  const sysid::FitPipelineResult linear = Fit(m, {});
  const Eigen::MatrixXd& xi = linear.model.coefficients();
  BOOST_TEST(xi(Term(linear.model, "v"), 0) == 1.0);
  BOOST_TEST(xi.col(0).cwiseAbs().sum() == 1.0);
  // The diagnosis skips the identity and ranks a Coulomb family first in v's equation.
  const validation::Diagnosis d = validation::Diagnose(linear.model, m.data);
  BOOST_REQUIRE(d.analysis.size() == 2u);
  BOOST_TEST(d.analysis[0].skipped);
  BOOST_TEST(d.analysis[0].findings.empty());
  BOOST_TEST(d.analysis[0].skip_reason.find("identity") != std::string::npos);
  for (const validation::EffectCandidate& c : d.ranking.candidates) BOOST_TEST(c.state == "v");
  BOOST_REQUIRE(d.refit_candidate.has_value());
  const validation::EffectCandidate& best = d.ranking.candidates[*d.refit_candidate];
  BOOST_TEST((best.family == validation::EffectFamily::kCoulomb ||
              best.family == validation::EffectFamily::kSmoothCoulomb),
             "first: " << best.label);
  // The refit with sign(v) simulates with event location: no divergence, and its free run
  // follows the data better than the linear model's (it sticks where the drive sticks).
  const sysid::FitPipelineResult coulomb = Fit(m, {"sign(v)"});
  BOOST_TEST(coulomb.model.switch_dim() == 1);
  BOOST_TEST(coulomb.model.coefficients()(Term(coulomb.model, "sign(v)"), 1) < 0.0);
  const validation::Comparison with = validation::Compare(coulomb.model, m.data);
  const validation::Comparison without = validation::Compare(linear.model, m.data);
  BOOST_TEST(!with.any_diverged());
  BOOST_TEST(with.free_runs.front().method.find("adams") != std::string::npos);
  BOOST_TEST(with.states[0].simulation.rmse < without.states[0].simulation.rmse);
  BOOST_TEST(with.states[1].simulation.rmse < without.states[1].simulation.rmse);
  // The drive is sampled far faster than its time scales: one RK4 sub-step per sample.
  BOOST_TEST(with.rk4_substeps == 1);
  // The refit leaves out the rows on the switching surface v = 0 (stuck, where sign(v) is
  // undefined) and recovers the physics: v' = (F − F_c sign(v) − c v)/m = 2 F − 2 sign(v) − 4 v.
  // 3%: the quantised position differentiated twice leaves a noisy target (R² about 0.34), and
  // rows just off the surface still carry the stencils' smoothing of the kinks.
  BOOST_TEST(coulomb.fit.switching.dropped > 1000);
  BOOST_TEST(coulomb.model.coefficients()(Term(coulomb.model, "x"), 1) == 0.0);
  BOOST_TEST(std::abs(coulomb.model.coefficients()(Term(coulomb.model, "F"), 1) / 2.0 - 1.0) < 0.03);
  BOOST_TEST(std::abs(coulomb.model.coefficients()(Term(coulomb.model, "sign(v)"), 1) / -2.0 - 1.0) <
             0.03);
  BOOST_TEST(std::abs(coulomb.model.coefficients()(Term(coulomb.model, "v"), 1) / -4.0 - 1.0) < 0.03);
  // The second round on it: nothing is proposed, nothing is spurious, and the residual (without
  // the stuck rows) is not called structured.
  const validation::Diagnosis clean = validation::Diagnose(coulomb.model, m.data);
  BOOST_TEST(clean.switching_rows > 1000);
  BOOST_TEST(!clean.refit_candidate.has_value());
  BOOST_TEST(clean.unexplained.empty());
  for (const validation::TermRemoval& r : clean.removals) BOOST_TEST(!r.spurious, r.term);
  // Without leaving those rows out (the fit of the report that opened this work) every
  // coefficient is biased, and a spring term x appears in v' (the drive has none; with an
  // absolute threshold the fit keeps it, traded against the drift of the position): the removal
  // test flags it; the true terms v, F and sign(v) earn their place.
  const sysid::FitPipelineResult biased = Fit(m, {"sign(v)"}, false);
  BOOST_TEST(biased.fit.switching.dropped == 0);
  const validation::Diagnosis second = validation::Diagnose(biased.model, m.data);
  bool spring = false;
  for (const validation::TermRemoval& r : second.removals) {
    BOOST_TEST(r.state == "v");
    if (r.term == "x") {
      spring = true;
      BOOST_TEST(r.spurious);
      BOOST_TEST(r.simulation_check == 1);
      BOOST_TEST(r.k_step_without <= r.k_step_with);
    } else {
      BOOST_TEST(!r.spurious, r.term);
      BOOST_TEST(r.criterion_change > 10.0, r.term);
    }
  }
  BOOST_TEST(spring, "the fit kept no x term in v' to test");
}

BOOST_AUTO_TEST_CASE(windows_on_several_threads_equal_one_thread) {
  validation::StickSlipOptions options;
  options.duration = 4.0;
  const Measured m = Measure(options);
  const sysid::SparseModel model = Fit(m, {"sign(v)"}).model;
  validation::PredictionOptions one;
  one.threads = 1;
  validation::PredictionOptions three;
  three.threads = 3;
  const auto a = validation::PredictKStep(model, m.data, {1, 10, 50}, one);
  const auto b = validation::PredictKStep(model, m.data, {1, 10, 50}, three);
  for (std::size_t h = 0; h < 3; ++h) {
    const Eigen::MatrixXd& pa = a.predicted[h].front();
    const Eigen::MatrixXd& pb = b.predicted[h].front();
    BOOST_TEST(((pa.array() == pb.array()) || (pa.array().isNaN() && pb.array().isNaN())).all());
  }
  BOOST_TEST(a.failed_windows == b.failed_windows);
}

BOOST_AUTO_TEST_CASE(automatic_substeps_keep_eight_for_a_fast_oscillator) {
  // x'' = −ω² x with ω = 2π·5 rad/s sampled at 50 Hz (ωΔt = 0.63): RK4 with 1, 2 or 4 steps
  // per sample misses 1e-9 of the range over 50 samples, so the choice stays at 8.
  const double omega = 2.0 * M_PI * 5.0;
  const sysid::Library library = sysid::Library::FromStrings({"x", "v"});
  Eigen::MatrixXd xi(2, 2);
  xi << 0.0, -omega * omega, 1.0, 0.0;
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.02, {"x", "v"}, {}, library, xi);
  sysid::Trajectory data;
  data.state_names = {"x", "v"};
  sysid::Episode e;
  e.t = Eigen::VectorXd::LinSpaced(301, 0.0, 6.0);
  e.x.resize(301, 2);
  for (int k = 0; k < 301; ++k) e.x.row(k) << std::cos(omega * e.t[k]), -omega * std::sin(omega * e.t[k]);
  e.u.resize(301, 0);
  data.episodes.push_back(e);
  BOOST_TEST(validation::ChooseRk4Substeps(model, data, 50) == validation::kMaxAutoSubsteps);
  // At 2 kHz the same oscillator needs one.
  e.t = Eigen::VectorXd::LinSpaced(301, 0.0, 0.15);
  for (int k = 0; k < 301; ++k) e.x.row(k) << std::cos(omega * e.t[k]), -omega * std::sin(omega * e.t[k]);
  data.episodes.front() = e;
  BOOST_TEST(validation::ChooseRk4Substeps(model, data, 50) == 1);
}

// On the drive's linear model some significant candidates lower the held-out BIC but raise the
// held-out simulation error: they are refuted, ranked after every candidate that is not, and the
// winner is confirmed by simulation.
BOOST_AUTO_TEST_CASE(a_candidate_the_simulation_refutes_is_never_first) {
  const LinearDrive drive = FitLinearDrive();
  const Measured& m = drive.measured;
  const sysid::SparseModel& model = drive.model;
  const validation::Diagnosis d = validation::Diagnose(model, m.data, {});
  const auto& candidates = d.ranking.candidates;
  const auto winner = d.ranking.winner();
  BOOST_TEST_REQUIRE(winner.has_value());
  BOOST_TEST(candidates[*winner].simulation_check > 0);
  long refuted = 0;
  bool after_refuted = false;
  for (const validation::EffectCandidate& c : candidates) {
    if (!c.significant) break;
    if (c.simulation_check < 0) {
      ++refuted;
      BOOST_TEST(c.criterion_change < -10.0);  // significant by the regression
      after_refuted = true;
    } else {
      BOOST_TEST(!after_refuted, c.label << " follows a refuted candidate");
    }
  }
  BOOST_TEST(refuted > 0);
}

// A form outside the catalogue that the catalogue already proposes (x^3, cubic stiffness on the
// position x) is that candidate, not a second one that would tie with it; a new form stays.
BOOST_AUTO_TEST_CASE(a_form_the_catalogue_proposes_is_not_listed_twice) {
  const LinearDrive drive = FitLinearDrive();
  const Measured& m = drive.measured;
  const sysid::SparseModel& model = drive.model;
  const validation::ModelResiduals residuals = validation::ComputeModelResiduals(model, m.data, {});
  validation::EffectOptions effects;
  effects.roles = {{"x", validation::VariableRole::kPosition}};
  effects.form_terms = {"x^3", "x*F"};
  const std::vector<validation::EffectCandidate> candidates =
      validation::EffectCatalogue(model, residuals, effects);
  long cubic = 0, cubic_forms = 0, product_forms = 0;
  for (const validation::EffectCandidate& c : candidates) {
    if (c.state != "v") continue;
    if (c.term == "x^3") {
      ++cubic;
      cubic_forms += c.family == validation::EffectFamily::kForm;
    }
    product_forms += c.family == validation::EffectFamily::kForm && c.term == "x*F";
  }
  BOOST_TEST(cubic == 1);
  BOOST_TEST(cubic_forms == 0);
  BOOST_TEST(product_forms == 1);
}

BOOST_AUTO_TEST_CASE(declared_roles_choose_the_families) {
  const LinearDrive drive = FitLinearDrive();
  const Measured& m = drive.measured;
  const sysid::SparseModel& model = drive.model;
  // Inferred (x' = v): x a position or angle, so rotated gravity (cos x) is among the candidates;
  // declared a position (a linear axis in metres), it is not, and stiffness still is.
  const auto families = [&](const validation::EffectOptions& effects) {
    validation::DiagnoseOptions options;
    options.effects = effects;
    const validation::Diagnosis d = validation::Diagnose(model, m.data, options);
    std::vector<std::string> terms;
    // The catalogue's families (forms outside it follow the residual, not the roles).
    for (const validation::EffectCandidate& c : d.ranking.candidates) {
      if (c.family != validation::EffectFamily::kForm) terms.push_back(c.term);
    }
    return terms;
  };
  const auto has = [](const std::vector<std::string>& terms, const std::string& t) {
    return std::find(terms.begin(), terms.end(), t) != terms.end();
  };
  // x's own equation is an identity and gets nothing; the families on x enter v's equation.
  validation::EffectOptions inferred;
  const std::vector<std::string> a = families(inferred);
  BOOST_TEST(has(a, "cos(x)"));
  BOOST_TEST(has(a, "x^3"));
  BOOST_TEST(has(a, "sign(v)"));
  validation::EffectOptions declared;
  declared.roles = {{"x", validation::VariableRole::kPosition}};
  const std::vector<std::string> b = families(declared);
  BOOST_TEST(!has(b, "cos(x)"));
  BOOST_TEST(!has(b, "sin(x)"));
  BOOST_TEST(has(b, "x^3"));
  BOOST_TEST(!has(b, "sign(x)"));
  declared.roles = {{"x", validation::VariableRole::kAngle}};
  BOOST_TEST(has(families(declared), "cos(x)"));
  // A rate declared for x: friction on x, no stiffness.
  declared.roles = {{"x", validation::VariableRole::kRate}};
  const std::vector<std::string> c = families(declared);
  BOOST_TEST(has(c, "sign(x)"));
  BOOST_TEST(!has(c, "x^3"));
  declared.roles = {{"y", validation::VariableRole::kRate}};
  BOOST_CHECK_EXCEPTION(families(declared), std::invalid_argument,
                        MessageContains("--role y=rate: not a state of the model"));
  BOOST_CHECK_EXCEPTION(validation::ParseVariableRole("angular"), std::invalid_argument,
                        MessageContains("expected angle, position or rate"));
}

BOOST_AUTO_TEST_CASE(ties_are_the_candidates_within_the_margin_of_the_winner) {
  validation::EffectRanking ranking;
  const auto candidate = [](double change, bool significant) {
    validation::EffectCandidate c;
    c.criterion_change = change;
    c.significant = significant;
    return c;
  };
  ranking.candidates = {candidate(-400, true), candidate(-395, true), candidate(-300, true),
                        candidate(-405, false)};
  BOOST_TEST(ranking.ties() == std::vector<std::size_t>{1});
  BOOST_TEST(ranking.ties(200.0) == (std::vector<std::size_t>{1, 2}));
  ranking.candidates[1].simulation_check = -1;  // refuted: never a tie
  BOOST_TEST(ranking.ties(200.0) == std::vector<std::size_t>{2});
  ranking.candidates.front().significant = false;
  ranking.candidates[1].significant = false;
  ranking.candidates[2].significant = false;
  BOOST_TEST(ranking.ties().empty());
}

BOOST_AUTO_TEST_SUITE_END()
