// Tests of sysid/pipeline.hpp: the whole fit (library composition, method, ensemble, metadata
// with typed provenance) on a forced, damped oscillator whose coefficients are known exactly.
#include "sysid/pipeline.hpp"

#include <boost/test/unit_test.hpp>
#include <random>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// x' = v, v' = −4 x − 0.5 v + 2 u: three episodes of 400 samples at dt = 0.01 s from different
// initial states, the force u constant within each (so dx/dt is smooth and fd4 differentiates it
// to O(dt⁴)), simulated at rtol 1e-10 from the true model (the default integrator: ERK).
sysid::Trajectory ForcedOscillator() {
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(3, 2);
  xi(1, 0) = 1.0;                                  // x' = v
  xi(0, 1) = -4.0, xi(1, 1) = -0.5, xi(2, 1) = 2.0;  // v' = −4x − 0.5v + 2u
  const sysid::SparseModel truth(sysid::TimeKind::kContinuous, 0.01, {"x", "v"}, {"u"},
                                 sysid::Library::FromStrings({"x", "v", "u"}), xi);
  integrators::AdaptiveOptions tight;
  tight.relative_tolerance = 1e-10;
  tight.absolute_tolerance = 1e-12;
  sysid::Trajectory data;
  data.source = "oscillator";
  data.state_names = {"x", "v"};
  data.control_names = {"u"};
  const double forces[] = {-1.0, 0.5, 1.5};
  for (int e = 0; e < 3; ++e) {
    sysid::Episode episode;
    episode.id = e;
    const int n = 400;
    episode.t = Eigen::VectorXd::LinSpaced(n, 0.0, 0.01 * (n - 1));
    episode.u = Eigen::MatrixXd::Constant(n, 1, forces[e]);
    const Eigen::Vector2d x0(1.0 - 0.7 * e, 0.3 * e);
    const integrators::SimulationResult run = truth.Simulate(x0, episode.t, episode.u, tight);
    BOOST_REQUIRE(run.status == integrators::SimulationStatus::kSuccess);
    episode.x = run.states;
    data.episodes.push_back(episode);
  }
  return data;
}

sysid::FitPipelineOptions Options() {
  sysid::FitPipelineOptions options;
  options.fit.derivative = sysid::ParseDerivativeSpec("fd4");
  options.fit.stlsq.alpha = 0.0;
  options.fit.stlsq.threshold = 0.1;
  return options;
}

// The coefficient of `term` in the equation of state k.
double Coefficient(const sysid::SparseModel& model, const std::string& term, int k) {
  const auto& names = model.library().names();
  const auto it = std::find(names.begin(), names.end(), term);
  BOOST_REQUIRE(it != names.end());
  return model.coefficients()(it - names.begin(), k);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(pipeline)

// The default library (poly:2 over x, v, u: 10 terms) and STLSQ give the true support and
// coefficients. Tolerance 1e-5 absolute: fd4's truncation error at dt = 0.01 on a signal with
// frequency 2 rad/s is ~(2·0.01)⁴/30 relative, and the simulation's error is ~1e-10.
BOOST_AUTO_TEST_CASE(recovers_the_oscillator_and_records_what_it_did) {
  const sysid::Trajectory data = ForcedOscillator();
  sysid::Provenance given;
  given.data = "oscillator.csv";
  given.time_column = "time";
  const sysid::FitPipelineResult r = sysid::RunFitPipeline(data, Options(), given);
  BOOST_TEST(r.library.size() == 10);
  BOOST_TEST(r.model.num_nonzero() == 4);
  BOOST_TEST(std::abs(Coefficient(r.model, "v", 0) - 1.0) < 1e-5);
  BOOST_TEST(std::abs(Coefficient(r.model, "x", 1) + 4.0) < 1e-5);
  BOOST_TEST(std::abs(Coefficient(r.model, "v", 1) + 0.5) < 1e-5);
  BOOST_TEST(std::abs(Coefficient(r.model, "u", 1) - 2.0) < 1e-5);
  // The provenance: what the caller gave, completed by the pipeline.
  const sysid::Provenance& p = r.model.provenance();
  BOOST_TEST(p.data == "oscillator.csv");
  BOOST_TEST(p.time_column == "time");
  BOOST_TEST(p.samples == r.fit.num_samples);
  BOOST_TEST(p.episodes == 3);
  BOOST_TEST(p.library == std::vector<std::string>{"poly:2"});
  BOOST_TEST(p.method == "stlsq");
  BOOST_TEST(*p.threshold == 0.1);
  BOOST_TEST(p.derivative == "fd4");
  // The fit's metrics, in the model file.
  const nlohmann::json meta = nlohmann::json::parse(r.model.ToJson());
  BOOST_TEST(meta["fit"]["rank"] == 10);
  BOOST_TEST(meta["fit"]["r_squared"]["v"].get<double>() > 0.999999);
  BOOST_TEST(!meta.contains("ensemble"));
  BOOST_TEST(!meta.contains("stlsq_coefficients"));
}

// Specs and extra terms are concatenated in order; best-subset selection finds the same model.
BOOST_AUTO_TEST_CASE(best_subset_with_composed_library) {
  sysid::FitPipelineOptions options = Options();
  options.libraries = {"poly:1"};
  options.terms = {"sin(x)", "v*u"};
  options.fit.method = sysid::FitMethod::kBestSubset;
  options.fit.subset.threshold = 0.1;
  options.fit.subset.max_terms = 3;
  const sysid::FitPipelineResult r = sysid::RunFitPipeline(ForcedOscillator(), options);
  const std::vector<std::string> names = {"1", "x", "v", "u", "sin(x)", "v*u"};
  BOOST_TEST(r.library.names() == names);
  BOOST_TEST(r.model.num_nonzero() == 4);
  BOOST_TEST(std::abs(Coefficient(r.model, "x", 1) + 4.0) < 1e-5);
  BOOST_TEST(r.model.provenance().method == "best-subset");
  BOOST_TEST(r.model.provenance().extra_terms == options.terms);
}

// The ensemble: its report and the STLSQ coefficients beside the ensemble's median model. On
// noise-free data every bootstrap sample gives the true support: inclusion exactly 1 or 0.
BOOST_AUTO_TEST_CASE(ensemble_reports_inclusion) {
  sysid::FitPipelineOptions options = Options();
  options.use_ensemble = true;
  options.ensemble.num_models = 5;
  options.ensemble.seed = 3;
  const sysid::FitPipelineResult r = sysid::RunFitPipeline(ForcedOscillator(), options);
  BOOST_REQUIRE(r.ensemble.has_value());
  BOOST_TEST(r.model.num_nonzero() == 4);
  const nlohmann::json meta = nlohmann::json::parse(r.model.metadata_json());
  BOOST_TEST(meta["ensemble"]["models"] == 5);
  BOOST_TEST(meta["ensemble"]["terms"].size() == 20u);
  for (const auto& t : meta["ensemble"]["terms"]) {
    const double p = t["inclusion"].get<double>();
    BOOST_TEST((p == 0.0 || p == 1.0));
  }
  BOOST_TEST(meta.contains("stlsq_coefficients"));
}

BOOST_AUTO_TEST_CASE(refuses_what_cannot_work) {
  sysid::FitPipelineOptions options = Options();
  options.use_ensemble = true;
  options.fit.method = sysid::FitMethod::kBestSubset;
  BOOST_CHECK_EXCEPTION(sysid::RunFitPipeline(ForcedOscillator(), options), std::invalid_argument,
                        MessageContains("best-subset"));
  options = Options();
  options.terms = {"sin("};
  BOOST_CHECK_THROW(sysid::RunFitPipeline(ForcedOscillator(), options), std::invalid_argument);
  options = Options();
  options.libraries = {"poly:2:y"};  // no variable y
  BOOST_CHECK_THROW(sysid::RunFitPipeline(ForcedOscillator(), options), std::invalid_argument);
}

// Derived columns are added to new data as the fit did, once: an existing column is kept.
BOOST_AUTO_TEST_CASE(derived_columns_are_repeated_on_new_data) {
  std::ostringstream csv;
  csv << "t,x\n";
  for (int k = 0; k < 50; ++k) csv << 0.1 * k << ',' << 3.0 * 0.1 * k << '\n';  // x = 3t
  sysid::Table table = sysid::ParseCsv(csv.str(), "inline.csv");
  sysid::TrajectoryColumns layout;
  layout.state = {"x"};
  sysid::AddDerivedColumns(table, {{"v", "x", "fd"}, {"x", "v", "fd"}}, layout);
  BOOST_REQUIRE(table.names.size() == 3u);
  BOOST_TEST(table.names[2] == "v");
  for (long r = 0; r < table.values.rows(); ++r) {
    BOOST_TEST(std::abs(table.values(r, 2) - 3.0) < 1e-12);  // exact for a linear signal
  }
  BOOST_CHECK_EXCEPTION(sysid::AddDerivedColumns(table, {{"w", "x", "bogus"}}, layout),
                        std::runtime_error, MessageContains("derived column 'w'"));
}

// --derive v=d(x) makes x' = v an identity: kept exactly (1 on v, 0 elsewhere, also where the fit
// would have put a small coefficient), added to a library that lacks the term v, and held fixed by
// the refinement; a derived column that is not a state makes none.
BOOST_AUTO_TEST_CASE(identities_of_derived_columns_are_kept_exact) {
  const sysid::Trajectory data = ForcedOscillator();
  sysid::Provenance provenance;
  provenance.derived_columns.push_back({"v", "x", "fd4"});
  BOOST_TEST(sysid::IdentitiesFrom(provenance.derived_columns, data.state_names).size() == 1u);
  BOOST_TEST(sysid::IdentitiesFrom({{"w", "x", "fd4"}}, data.state_names).empty());
  sysid::FitPipelineOptions options = Options();
  options.libraries = {"poly:1:x,u"};  // 1, x, u: no term v
  options.terms = {"x*v"};
  options.fit.stlsq.threshold = 0.0;   // nothing is cut: the identity's zeros are its own
  options.refine = true;
  const sysid::FitPipelineResult result = sysid::RunFitPipeline(data, options, provenance);
  const sysid::SparseModel& model = result.model;
  BOOST_REQUIRE(model.library().IndexOf("v") >= 0);
  for (int j = 0; j < model.library().size(); ++j) {
    const bool is_v = j == model.library().IndexOf("v");
    BOOST_TEST(model.coefficients()(j, 0) == (is_v ? 1.0 : 0.0), "term " << j);
  }
  // The other equation is fitted and refined as before: v' = −4 x − 0.5 v + 2 u (fd4 error
  // ~1e-6 at dt = 0.01, refinement on exact data: 1e-4 is loose).
  BOOST_TEST(std::abs(Coefficient(model, "x", 1) + 4.0) < 1e-4);
  BOOST_TEST(std::abs(Coefficient(model, "u", 1) - 2.0) < 1e-4);
  // R² of the identity is that of x' = v on the differentiated targets: 1 to fd4's error.
  BOOST_TEST(result.fit.r_squared[0] > 0.999999);
  // The ensemble's members hold it too: exactly 1, no spread.
  options.refine = false;
  options.use_ensemble = true;
  options.ensemble.num_models = 8;
  const sysid::FitPipelineResult bagged = sysid::RunFitPipeline(data, options, provenance);
  const int v = bagged.model.library().IndexOf("v");
  BOOST_TEST(bagged.model.coefficients()(v, 0) == 1.0);
  BOOST_TEST(bagged.ensemble->std(v, 0) == 0.0);
  // An explicit identity naming a missing term is refused by FitModel itself.
  sysid::FitOptions fit = Options().fit;
  fit.identities = {{"x", "v"}};
  BOOST_CHECK_EXCEPTION(sysid::FitModel(data, sysid::Library::FromStrings({"x", "u"}), fit),
                        std::invalid_argument, MessageContains("the library has no term 'v'"));
  fit.identities = {{"x", "q"}};
  BOOST_CHECK_EXCEPTION(sysid::FitModel(data, sysid::Library::FromStrings({"x", "v"}), fit),
                        std::invalid_argument, MessageContains("both must be states"));
}

// The absolute threshold cuts a small coefficient of a large input however well it explains the
// data: the fit says so (the control's every term removed; the equation's R² below a half) and
// suggests --normalize, which keeps the term.
BOOST_AUTO_TEST_CASE(a_fit_that_drops_a_control_says_so) {
  sysid::Trajectory data = ForcedOscillator();
  for (sysid::Episode& e : data.episodes) e.u *= 200.0;  // the same force in units 200x smaller
  sysid::FitPipelineOptions options = Options();
  options.libraries = {"poly:1"};
  options.fit.stlsq.threshold = 0.05;  // above 2/200 = 0.01, the input's true coefficient
  const sysid::FitPipelineResult cut = sysid::RunFitPipeline(data, options);
  BOOST_TEST(Coefficient(cut.model, "u", 1) == 0.0);
  bool control = false, variance = false;
  for (const std::string& w : cut.warnings) {
    control = control || (w.find("every term of the control 'u' was removed") != std::string::npos &&
                          w.find("--normalize") != std::string::npos);
    variance = variance || w.find("the equation of v explains only") != std::string::npos;
  }
  BOOST_TEST(control);
  BOOST_TEST(variance);
  options.fit.stlsq.normalize_columns = true;
  const sysid::FitPipelineResult kept = sysid::RunFitPipeline(data, options);
  BOOST_TEST(std::abs(Coefficient(kept.model, "u", 1) - 0.01) < 1e-6);
  for (const std::string& w : kept.warnings) BOOST_TEST(w.find("control") == std::string::npos, w);
  // Best-subset selection that leaves the control out says so too, with no threshold to blame:
  // here the recorded input is replaced by an unrelated seeded signal, which no support needs.
  sysid::Trajectory unrelated = ForcedOscillator();
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (sysid::Episode& e : unrelated.episodes) {
    for (Eigen::Index k = 0; k < e.u.rows(); ++k) e.u(k, 0) = normal(rng);
  }
  sysid::FitPipelineOptions subset = Options();
  subset.libraries = {"poly:1"};
  subset.fit.method = sysid::FitMethod::kBestSubset;
  const sysid::FitPipelineResult selected = sysid::RunFitPipeline(unrelated, subset);
  BOOST_TEST(Coefficient(selected.model, "u", 1) == 0.0);
  bool left_out = false;
  for (const std::string& w : selected.warnings) {
    left_out = left_out || w.find("every term of the control 'u' was left out by best-subset "
                                  "selection") != std::string::npos;
  }
  BOOST_TEST(left_out);
}

// --exclude removes a term from the composed library (recorded in the provenance), refuses a
// term that is not in it, and one an identity needs.
BOOST_AUTO_TEST_CASE(excluded_terms_leave_the_library) {
  const sysid::Trajectory data = ForcedOscillator();
  sysid::FitPipelineOptions options = Options();
  options.libraries = {"poly:1"};
  options.exclude_terms = {"1", "u"};
  const sysid::FitPipelineResult result = sysid::RunFitPipeline(data, options);
  BOOST_TEST(result.model.library().names() == (std::vector<std::string>{"x", "v"}));
  BOOST_TEST(result.model.provenance().excluded_terms ==
             (std::vector<std::string>{"1", "u"}));
  options.exclude_terms = {"x^2"};
  BOOST_CHECK_EXCEPTION(sysid::RunFitPipeline(data, options), std::invalid_argument,
                        MessageContains("--exclude 'x^2': not a term of the library"));
  sysid::Provenance provenance;
  provenance.derived_columns.push_back({"v", "x", "fd4"});
  options.exclude_terms = {"v"};
  BOOST_CHECK_EXCEPTION(sysid::RunFitPipeline(data, options, provenance), std::invalid_argument,
                        MessageContains("the identity x' = v needs this term"));
}

BOOST_AUTO_TEST_SUITE_END()
