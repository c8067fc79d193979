// Tests of validation/diagnose.hpp: the diagnosis pipeline finds a missing Coulomb friction term
// in data made with it, names it as the refit's term, and refuses bad user terms.
#include "validation/diagnose.hpp"

#include <algorithm>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <limits>
#include <random>
#include <functional>
#include <stdexcept>
#include <string>

#include "integrators/cvode.hpp"
#include "integrators/ode.hpp"
#include "sysid/fit.hpp"
#include "test_util.hpp"
#include "validation/friction_data.hpp"

using test_util::MessageContains;

namespace {

// x[k+1] = 0.9 x + 0.5 u − 0.05 sign(x) + 0.001·N(0, 1), u uniform in [−1, 1]: 4 episodes of 150
// samples, seeded (validation_test::FrictionMap).
sysid::Trajectory FrictionData() {
  sysid::Trajectory data = validation_test::FrictionMap(0.05, 0.001, 5);
  data.source = "friction.csv";
  return data;
}

// v' = −x − 0.3 v + u + extra(x, v): 4 episodes of 1500 samples at 10 ms under a held input
// switching every 50 samples (seeded), integrated by CVODE at rtol 1e-10.
sysid::Trajectory SecondOrderData(const std::string& source,
                                  const std::function<double(double x, double v)>& extra) {
  const integrators::FunctionOde truth(
      2, 1, [&](double, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -x[0] - 0.3 * x[1] + u[0] + extra(x[0], x[1]);
      });
  sysid::Trajectory data;
  data.source = source;
  data.state_names = {"x", "v"};
  data.control_names = {"u"};
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> level(-1.0, 1.0);
  for (int e = 0; e < 4; ++e) {
    sysid::Episode episode;
    episode.id = e;
    const int n = 1500;
    episode.t = Eigen::VectorXd::LinSpaced(n, 0.0, 0.01 * (n - 1));
    episode.u.resize(n, 1);
    double held = 0.0;
    for (int k = 0; k < n; ++k) {
      if (k % 50 == 0) held = level(rng);
      episode.u(k, 0) = held;
    }
    integrators::CvodeOptions tight;
    tight.relative_tolerance = 1e-10;
    tight.absolute_tolerance = 1e-12;
    const auto run = integrators::CvodeIntegrator(tight).Integrate(
        truth, Eigen::Vector2d(0.3 * e - 0.4, 0.0), episode.t, episode.u);
    if (!run.ok()) throw std::runtime_error("CVODE failed on " + source);
    episode.x = run.states;
    data.episodes.push_back(episode);
  }
  return data;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(diagnose)

// The friction is 10% of the step size of x: the diagnosis ranks sign(x) first, significant, with
// the true coefficient −0.05 within 5e-3 (the noise, 0.001 per step over the ~450 training rows, and
// the linear terms' error absorbed while sign(x) was missing, bound the estimate).
BOOST_AUTO_TEST_CASE(finds_the_missing_friction) {
  const sysid::Trajectory data = FrictionData();
  const sysid::SparseModel model = validation_test::FitMap(data);
  const validation::Diagnosis d = validation::Diagnose(model, data);
  BOOST_TEST(d.residual_kind == "discrete");
  BOOST_REQUIRE(d.refit_candidate.has_value());
  const validation::EffectCandidate& c = d.ranking.candidates[*d.refit_candidate];
  BOOST_TEST(c.term == "sign(x)");
  BOOST_TEST((c.family == validation::EffectFamily::kCoulomb));
  BOOST_TEST(std::abs(c.coefficient + 0.05) < 5e-3);
  BOOST_TEST(d.num_episodes == 4);
  const nlohmann::json doc = nlohmann::json::parse(validation::DiagnosisJson(d));
  BOOST_TEST(doc["refit_term"] == "sign(x)");
  BOOST_TEST(doc["significant"] == true);
  BOOST_TEST(doc["residual"] == "discrete");
  BOOST_TEST(doc["effects"][0]["term"] == "sign(x)");
  BOOST_TEST(doc["residuals"].contains("x"));
}

// The model with the friction term leaves nothing significant: no refit is proposed.
BOOST_AUTO_TEST_CASE(complete_model_needs_no_refit) {
  const sysid::Trajectory data = FrictionData();
  const sysid::SparseModel model = validation_test::FitMap(data, {"x", "u", "sign(x)"});
  const validation::Diagnosis d = validation::Diagnose(model, data);
  BOOST_TEST(!d.refit_candidate.has_value());
  BOOST_TEST(!d.ranking.winner().has_value());
}

BOOST_AUTO_TEST_CASE(refuses_bad_user_terms_and_options) {
  const sysid::Trajectory data = FrictionData();
  const sysid::SparseModel model = validation_test::FitMap(data);
  validation::DiagnoseOptions options;
  options.effects.user_terms = {"log(x)"};  // x = 0 on the first row of episode 0: -inf
  BOOST_CHECK_EXCEPTION(validation::Diagnose(model, data, options), std::invalid_argument,
                        MessageContains("friction.csv (episode 0, sample 1): --term 'log(x)'"));
  options.effects.user_terms = {"sin("};
  BOOST_CHECK_EXCEPTION(validation::Diagnose(model, data, options), std::invalid_argument,
                        MessageContains("--term"));
  options.effects.user_terms.clear();
  options.residuals.num_bins = 0;
  BOOST_CHECK_THROW(validation::Diagnose(model, data, options), std::invalid_argument);
}

BOOST_AUTO_TEST_CASE(residual_kinds_parse) {
  for (const auto kind : {validation::ResidualKind::kAuto, validation::ResidualKind::kDerivative,
                          validation::ResidualKind::kOneStep}) {
    BOOST_TEST((validation::ParseResidualKind(validation::ToString(kind)) == kind));
  }
  BOOST_CHECK_EXCEPTION(validation::ParseResidualKind("two-step"), std::invalid_argument,
                        MessageContains("expected auto, derivative or one-step"));
}

// The check by simulation: the friction found in the data lowers the held-out k-step and free-run
// errors (confirmed); the verdict's rule; a refuted candidate is never the winner; no check at all
// with confirm_top = 0.
BOOST_AUTO_TEST_CASE(suggestions_are_checked_by_simulation) {
  const sysid::Trajectory data = FrictionData();
  const sysid::SparseModel model = validation_test::FitMap(data);
  const validation::Diagnosis d = validation::Diagnose(model, data);
  BOOST_REQUIRE(d.refit_candidate.has_value());
  const validation::EffectCandidate& c = d.ranking.candidates[*d.refit_candidate];
  BOOST_TEST(c.simulation_check == 1);
  BOOST_TEST(c.check_horizon == 10);
  BOOST_TEST(c.k_step_after < c.k_step_before);
  BOOST_TEST(c.free_run_after < c.free_run_before);
  const nlohmann::json j = nlohmann::json::parse(validation::DiagnosisJson(d));
  BOOST_TEST(j["effects"][0]["simulation_check"].get<std::string>() == "confirmed");
  BOOST_TEST(j["effects"][0]["k_step_error"]["after"].get<double>() == c.k_step_after);

  BOOST_TEST(validation::SimulationVerdict(1.0, 0.9, 1.0, 0.9) == 1);
  BOOST_TEST(validation::SimulationVerdict(1.0, 1.0, 1.0, 1.0) == 1);
  BOOST_TEST(validation::SimulationVerdict(1.0, 1.009, 1.0, 1.0) == 1);   // within the tolerance
  BOOST_TEST(validation::SimulationVerdict(1.0, 1.011, 1.0, 1.0) == -1);
  BOOST_TEST(validation::SimulationVerdict(1.0, 0.5, 1.0, 1.1) == -1);  // free run worse
  BOOST_TEST(validation::SimulationVerdict(1.0, 1.1, 1.0, 0.5) == -1);  // k-step worse
  const double inf = std::numeric_limits<double>::infinity();
  BOOST_TEST(validation::SimulationVerdict(1.0, 0.5, 1.0, inf) == -1);  // the run diverged
  BOOST_TEST(validation::SimulationVerdict(1.0, 0.5, inf, inf) == 1);   // it did before too

  validation::EffectRanking ranking = d.ranking;
  ranking.candidates.front().simulation_check = -1;
  const auto winner = ranking.winner();
  BOOST_TEST((!winner || *winner != 0u));

  validation::DiagnoseOptions unchecked;
  unchecked.confirm_top = 0;
  for (const auto& candidate : validation::Diagnose(model, data, unchecked).ranking.candidates) {
    BOOST_TEST(candidate.simulation_check == 0);
  }
  unchecked.confirm_horizon = 0;
  BOOST_CHECK_EXCEPTION(validation::Diagnose(model, data, unchecked), std::invalid_argument,
                        MessageContains("--confirm-horizon 0"));
}

// A hidden effect outside the catalogue: x' = v, v' = −x − 0.3 v + u + 0.8 x·v (a product term;
// no friction, drag, spring or gravity family is it). The residual is structured in x and v; the
// forms tried for it include x*v, which the diagnosis proposes, labelled as outside the catalogue,
// with the true coefficient to 5% (fd4 targets on clean data; the linear terms absorbed part of
// it before it was found, and the refit corrects them), and confirmed by simulation.
BOOST_AUTO_TEST_CASE(an_effect_outside_the_catalogue_is_found_as_a_form) {
  const sysid::Trajectory data =
      SecondOrderData("product.csv", [](double x, double v) { return 0.8 * x * v; });
  sysid::FitOptions fit;
  fit.derivative = sysid::ParseDerivativeSpec("fd4");
  const sysid::SparseModel model =
      sysid::FitModel(data, sysid::Library::FromStrings({"x", "v", "u"}), fit).model;
  const validation::Diagnosis d = validation::Diagnose(model, data);
  BOOST_REQUIRE(d.refit_candidate.has_value());
  const validation::EffectCandidate& c = d.ranking.candidates[*d.refit_candidate];
  BOOST_TEST_MESSAGE("form " << c.term << ": held-out 10-step error " << c.k_step_before
                              << " -> " << c.k_step_after << ", free run " << c.free_run_before
                              << " -> " << c.free_run_after);
  BOOST_TEST(c.family == validation::EffectFamily::kForm);
  BOOST_TEST(c.term == "x*v");
  BOOST_TEST(c.state == "v");
  BOOST_TEST(c.simulation_check == 1);
  const sysid::SparseModel refit = validation::ModelWithCandidate(model, d.residuals, c);
  BOOST_TEST(std::abs(refit.coefficients()(refit.library().IndexOf("x*v"), 1) / 0.8 - 1.0) < 0.05);
  // Explained: v's equation is not reported as unexplained (x's residual, fd4's truncation error,
  // is under 1% of its target and left alone).
  BOOST_TEST(d.unexplained.empty());
}

// v' = −x − 0.3 v + u + 0.8 exp(−(x/0.1)²): a bump no catalogue effect and no tried form (powers
// and products of x and u) captures. The diagnosis must say so, name x, propose nothing, and not
// call the true damping spurious because the bump dominates both fits.
BOOST_AUTO_TEST_CASE(an_effect_no_form_explains_is_reported_as_unexplained) {
  const sysid::Trajectory data = SecondOrderData(
      "bump.csv", [](double x, double) { return 0.8 * std::exp(-(x / 0.1) * (x / 0.1)); });
  sysid::FitOptions fit;
  fit.derivative = sysid::ParseDerivativeSpec("fd4");
  const sysid::SparseModel model =
      sysid::FitModel(data, sysid::Library::FromStrings({"x", "v", "u"}), fit).model;
  const validation::Diagnosis d = validation::Diagnose(model, data);
  BOOST_TEST(!d.refit_candidate.has_value());
  BOOST_REQUIRE(d.unexplained.size() == 1u);
  BOOST_TEST(d.unexplained[0].state == "v");
  const auto& variables = d.unexplained[0].variables;
  BOOST_TEST((std::find(variables.begin(), variables.end(), "x") != variables.end()));
  BOOST_TEST(!d.unexplained[0].tried.empty());
  // Forms to try next: new ones of the variables (x^4, abs(x), ...), none already tried.
  const auto& suggested = d.unexplained[0].suggested;
  BOOST_TEST(!suggested.empty());
  BOOST_TEST((std::find(suggested.begin(), suggested.end(), "abs(x)") != suggested.end()));
  for (const std::string& t : suggested) {
    BOOST_TEST((std::find(d.unexplained[0].tried.begin(), d.unexplained[0].tried.end(), t) ==
                d.unexplained[0].tried.end()), t);
  }
  for (const validation::TermRemoval& r : d.removals) {
    if (r.state == "v") BOOST_TEST(!r.spurious, r.term << " in v' flagged spurious");
  }
}

BOOST_AUTO_TEST_SUITE_END()
