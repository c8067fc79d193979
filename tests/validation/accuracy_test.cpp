#include "validation/accuracy.hpp"

#include <algorithm>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "envs/env.hpp"
#include "envs/protocol.hpp"
#include "sanitized.hpp"
#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// The recovered coefficients against the env's true model, looked up independently of the
// report's own table: the largest |recovered − true| over the true terms, and the count of
// non-zero coefficients that are not true terms.
void CheckAgainstTruth(const sysid::SparseModel& model, const std::string& env) {
  const envs::Task& task = envs::GetTask(env);
  const auto truth = task.TrueModel();
  BOOST_REQUIRE(!truth.empty());
  Eigen::MatrixXd expected = Eigen::MatrixXd::Zero(model.library().size(), model.state_dim());
  for (const envs::TrueTerm& term : truth) {
    const int row = model.library().IndexOf(term.term);
    BOOST_REQUIRE_MESSAGE(row >= 0, "true term " << term.term << " is in the paper's library");
    int column = 0;
    while (model.state_names()[column] != term.state) ++column;
    expected(row, column) = term.coefficient;
  }
  // 5e-5: the paper's claim, "to 4 decimal places".
  BOOST_TEST((model.coefficients() - expected).cwiseAbs().maxCoeff() <= 5e-5);
  for (int i = 0; i < expected.rows(); ++i) {
    for (int j = 0; j < expected.cols(); ++j) {
      BOOST_TEST(((expected(i, j) != 0.0) == (model.coefficients()(i, j) != 0.0)),
                 "support of " << model.library().names()[i] << " in " << model.state_names()[j]);
    }
  }
}

// The outcome of one seed of an ablation cell against the recipe ValidateEnv ran on that seed.
void CheckSameAsRecipe(const validation::AblationSeed& seed,
                       const validation::RecipeResult& recipe) {
  BOOST_TEST(seed.policy == recipe.exploration);
  BOOST_TEST(seed.passed == recipe.check.gate.passed);
  BOOST_TEST(seed.num_nonzero == recipe.check.num_nonzero);
  BOOST_TEST(seed.max_coefficient_error.has_value() ==
             recipe.check.max_coefficient_error.has_value());
  if (seed.max_coefficient_error && recipe.check.max_coefficient_error) {
    // The same data and fit: equal to the bit.
    BOOST_TEST(*seed.max_coefficient_error == *recipe.check.max_coefficient_error);
  }
  BOOST_TEST(seed.valid_horizon.value_or(-1) == recipe.check.prediction.valid_horizon.value_or(-1));
  BOOST_TEST(seed.horizons_evaluated == recipe.check.prediction.multi_step_error.rows());
}

// The lower median of the row's per-seed P', computed here from the seeds.
int LowerMedianNonzero(const validation::AblationRow& row) {
  std::vector<int> values;
  for (const auto& s : row.seeds) values.push_back(s.num_nonzero);
  std::sort(values.begin(), values.end());
  return values[(values.size() - 1) / 2];
}

}  // namespace

BOOST_AUTO_TEST_SUITE(accuracy)

// The gated recipe recovers Pendulum-v1 exactly from one 20-step rollout.
BOOST_AUTO_TEST_CASE(pendulum_gate_passes_with_exact_support_and_coefficients) {
  const validation::EnvValidation v = validation::ValidateEnv("pendulum");
  BOOST_TEST(v.env_id == "Pendulum-v1");
  BOOST_TEST(v.rollout_steps == 20);
  BOOST_TEST(v.passed());
  BOOST_TEST(v.gated.check.gate.reasons.empty());
  BOOST_TEST(v.gated.check.terms_spurious == 0);
  BOOST_TEST(v.gated.check.terms_missed == 0);
  BOOST_TEST(v.gated.check.terms_found == 7);
  BOOST_REQUIRE(v.gated.check.max_coefficient_error.has_value());
  BOOST_TEST(*v.gated.check.max_coefficient_error <= 5e-5);
  BOOST_REQUIRE(v.gated.model.has_value());
  CheckAgainstTruth(*v.gated.model, "Pendulum-v1");
  // P = 18 terms x 2 states; P' = the 7 true terms.
  BOOST_TEST(v.gated.check.num_parameters == 36);
  BOOST_TEST(v.gated.check.num_nonzero == 7);
}

// MountainCar: R random steps (the protocol's R, 50); the literal recipe fails here, best-subset
// does not.
BOOST_AUTO_TEST_CASE(mountaincar_gate_passes_with_exact_support_and_coefficients) {
  const validation::EnvValidation v = validation::ValidateEnv("mountaincar");
  BOOST_TEST(v.passed());
  BOOST_TEST(v.gated.check.terms_spurious == 0);
  BOOST_TEST(v.gated.check.terms_missed == 0);
  BOOST_REQUIRE(v.gated.model.has_value());
  CheckAgainstTruth(*v.gated.model, "MountainCarContinuous-v0");
  // The fitting data never reached a wall or clip in R steps from the reset band, and the
  // fitted samples are those of the rollout.
  BOOST_TEST(v.rollout_steps == envs::Protocol("mountaincar").rollout_steps);
  BOOST_TEST(v.gated.coverage.samples + v.gated.coverage.excluded == v.rollout_steps);
}

// The literal recipe's numbers are computed and reported next to the gated ones: the library is
// rank-deficient on the few samples (18 terms, rank below 18 on 20 Pendulum samples), and on
// MountainCar its coefficients are far from the truth (the failure the report shows).
BOOST_AUTO_TEST_CASE(literal_recipe_is_measured_and_reported) {
  const validation::EnvValidation pendulum = validation::ValidateEnv("pendulum");
  BOOST_TEST(pendulum.paper.name == "paper");
  BOOST_REQUIRE(pendulum.paper.model.has_value());
  BOOST_TEST(pendulum.paper.rank_deficient);
  BOOST_TEST(pendulum.paper.rank < 18);
  BOOST_TEST(pendulum.paper.check.num_parameters == 36);
  BOOST_TEST(pendulum.paper_parameters == 64);  // Table 1
  BOOST_TEST(pendulum.paper_nonzero == 10);
  BOOST_REQUIRE(pendulum.paper.check.max_coefficient_error.has_value());

  const validation::EnvValidation car = validation::ValidateEnv("mountaincar");
  BOOST_REQUIRE(car.paper.check.max_coefficient_error.has_value());
  BOOST_TEST(*car.paper.check.max_coefficient_error > 5e-5);
  BOOST_TEST(!car.paper.check.gate.passed);
  BOOST_TEST(car.paper.check.terms_spurious > 0);
  // Every true term appears in the table with its truth.
  int with_truth = 0;
  for (const auto& row : car.paper.check.coefficients)
    with_truth += row.truth.has_value() && *row.truth != 0.0;
  BOOST_TEST(with_truth == 7);
}

// A model one coefficient away from the truth (by twice the tolerance) is refused.
BOOST_AUTO_TEST_CASE(gate_refuses_a_perturbed_coefficient) {
  const validation::EnvValidation v = validation::ValidateEnv("pendulum");
  BOOST_REQUIRE(v.gated.model.has_value());
  const sysid::SparseModel& good = *v.gated.model;
  validation::ValidationOptions options;
  options.test_rollouts_per_policy = 1;
  BOOST_TEST(validation::CheckModel(good, "pendulum", options).gate.passed);

  Eigen::MatrixXd coefficients = good.coefficients();
  const int row = good.library().IndexOf("sin(theta)");
  coefficients(row, 1) += 1e-4;
  const sysid::SparseModel perturbed(good.time(), good.dt(), good.state_names(),
                                     good.control_names(), good.library(), coefficients);
  const validation::ModelCheck check = validation::CheckModel(perturbed, "pendulum", options);
  BOOST_TEST(!check.gate.passed);
  BOOST_REQUIRE(check.max_coefficient_error.has_value());
  BOOST_TEST(std::abs(*check.max_coefficient_error - 1e-4) < 1e-9);
  BOOST_REQUIRE(!check.gate.reasons.empty());
  BOOST_TEST(check.gate.reasons[0].find("coefficient error") != std::string::npos);

  // A spurious term, however small, breaks the exact support.
  coefficients = good.coefficients();
  coefficients(good.library().IndexOf("cos(theta)"), 0) = 1e-6;
  const sysid::SparseModel spurious(good.time(), good.dt(), good.state_names(),
                                    good.control_names(), good.library(), coefficients);
  const validation::ModelCheck support = validation::CheckModel(spurious, "pendulum", options);
  BOOST_TEST(!support.gate.passed);
  BOOST_TEST(support.terms_spurious == 1);
}

// The approximate envs are judged by prediction; the gate names the horizon it needs.
BOOST_AUTO_TEST_CASE(cartpole_is_judged_by_its_prediction_horizon) {
  const validation::EnvValidation v = validation::ValidateEnv("cartpole");
  BOOST_TEST(!v.gated.check.max_coefficient_error.has_value());
  BOOST_TEST(v.min_horizon > 1);
  BOOST_TEST(v.passed());
  BOOST_REQUIRE(v.gated.check.prediction.valid_horizon.has_value());
  BOOST_TEST(*v.gated.check.prediction.valid_horizon >= v.min_horizon);
  // A model that only keeps the state (x[k+1] = x[k]) has no valid horizon worth the name.
  const sysid::SparseModel& model = *v.gated.model;
  Eigen::MatrixXd identity = Eigen::MatrixXd::Zero(model.library().size(), model.state_dim());
  for (int j = 0; j < model.state_dim(); ++j) {
    identity(model.library().IndexOf(model.state_names()[j]), j) = 1.0;
  }
  const sysid::SparseModel frozen(model.time(), model.dt(), model.state_names(),
                                  model.control_names(), model.library(), identity);
  const validation::ModelCheck check = validation::CheckModel(frozen, "cartpole");
  BOOST_TEST(!check.gate.passed);
}

BOOST_AUTO_TEST_CASE(same_seed_gives_the_same_model) {
  const validation::EnvValidation a = validation::ValidateEnv("pendulum");
  const validation::EnvValidation b = validation::ValidateEnv("pendulum");
  BOOST_TEST(
      (a.gated.model->coefficients() - b.gated.model->coefficients()).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST(
      (a.paper.model->coefficients() - b.paper.model->coefficients()).cwiseAbs().maxCoeff() == 0.0);
}

// `sindy validate` runs the protocol table's settings (envs/protocol.hpp), the table that train
// and sweep read: library, R (rollout_steps, the R of train's SINDy data too), the
// exploration and its fallback, Table 1's P and P', and the fits' thresholds.
BOOST_AUTO_TEST_CASE(validate_runs_the_protocol_tables_settings) {
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const validation::EnvValidation v = validation::ValidateEnv(protocol.env_id);
    BOOST_TEST(v.env_id == protocol.env_id);
    BOOST_TEST(v.library_spec == protocol.library_spec);
    BOOST_TEST(v.rollout_steps == protocol.rollout_steps);
    BOOST_TEST(v.policy == protocol.validation_exploration);
    BOOST_TEST(v.paper.exploration == protocol.validation_exploration);
    BOOST_TEST((v.gated.exploration == protocol.validation_exploration ||
                v.gated.exploration == protocol.validation_fallback_exploration));
    BOOST_TEST(v.paper_parameters == protocol.paper_parameters);
    BOOST_TEST(v.paper_nonzero == protocol.paper_nonzero);
    BOOST_TEST(v.fit_threshold == protocol.fit_threshold);
    BOOST_TEST(v.paper.description.find("threshold 0.0009, ridge 0.05") != std::string::npos);
    BOOST_TEST(v.gated.description.find("up to " + std::to_string(protocol.subset_max_terms) +
                                        " terms") != std::string::npos);
    // Steps fitted plus steps dropped at clips: R, whatever the exploration.
    BOOST_TEST(v.gated.coverage.samples + v.gated.coverage.excluded <=
               protocol.rollout_steps);
  }
}

// Pendulum's gated recipe fits the paper's rollout, so the ablation's two exploration rows are
// the same data: they agree seed by seed and only the fitter differs. Each seed's literal and
// gated cells are ValidateEnv's recipes for that seed.
BOOST_AUTO_TEST_CASE(pendulum_ablation_varies_the_fitter_only) {
  const int seeds = 5;
  const std::vector<validation::AblationRow> rows = validation::RecipeAblation("pendulum", seeds);
  BOOST_TEST_REQUIRE(rows.size() == 4u);
  using E = validation::AblationExploration;
  using F = validation::AblationFitter;
  const std::vector<std::pair<E, F>> order = {
      {E::kPaper, F::kStlsq}, {E::kPaper, F::kBestSubset}, {E::kProject, F::kStlsq},
      {E::kProject, F::kBestSubset}};
  for (std::size_t r = 0; r < rows.size(); ++r) {
    BOOST_TEST_CONTEXT("row " << r) {
      const validation::AblationRow& row = rows[r];
      BOOST_TEST(row.env_id == "Pendulum-v1");
      BOOST_TEST((row.exploration == order[r].first));
      BOOST_TEST((row.fitter == order[r].second));
      BOOST_TEST(row.same_as_paper);
      BOOST_TEST(row.policy == "random");
      BOOST_TEST_REQUIRE(row.seeds.size() == static_cast<std::size_t>(seeds));
      int passed = 0;
      for (int i = 0; i < seeds; ++i) {
        BOOST_TEST(row.seeds[i].seed == static_cast<std::uint64_t>(i));
        passed += row.seeds[i].passed;
      }
      BOOST_TEST(row.passed == passed);
      BOOST_TEST(row.median_nonzero == LowerMedianNonzero(row));
      BOOST_TEST(row.median_max_coefficient_error.has_value());
    }
  }
  // The two exploration rows of each fitter agree on every seed.
  for (int f = 0; f < 2; ++f) {
    const validation::AblationRow& paper = rows[f];
    const validation::AblationRow& project = rows[2 + f];
    BOOST_TEST(paper.passed == project.passed);
    BOOST_TEST(paper.median_nonzero == project.median_nonzero);
    BOOST_TEST(*paper.median_max_coefficient_error == *project.median_max_coefficient_error);
    for (int i = 0; i < seeds; ++i) {
      BOOST_TEST(paper.seeds[i].num_nonzero == project.seeds[i].num_nonzero);
      BOOST_TEST(*paper.seeds[i].max_coefficient_error == *project.seeds[i].max_coefficient_error);
      BOOST_TEST(paper.seeds[i].passed == project.seeds[i].passed);
    }
  }
  // Best-subset passes every seed with the 7 true terms; the error never passes 5% of the range
  // within the 200 steps of an episode, so the median horizon is the evaluated one, censored.
  for (int r : {1, 3}) {
    BOOST_TEST(rows[r].passed == seeds);
    BOOST_TEST(rows[r].median_nonzero == 7);
    BOOST_TEST(*rows[r].median_max_coefficient_error <= 5e-5);
    BOOST_TEST(rows[r].median_never_passed);
    BOOST_TEST(rows[r].median_horizon == 200);
  }
  // STLSQ: seed 2 is refused (the literal recipe keeps all 36 terms there), the others pass.
  BOOST_TEST(rows[0].passed == seeds - 1);
  BOOST_TEST(!rows[0].seeds[2].passed);
  BOOST_TEST(rows[0].seeds[2].num_nonzero == 36);
  for (int i = 0; i < seeds; ++i) {
    validation::ValidationOptions options;
    options.seed = static_cast<std::uint64_t>(i);
    const validation::EnvValidation v = validation::ValidateEnv("pendulum", options);
    BOOST_TEST_CONTEXT("seed " << i) {
      CheckSameAsRecipe(rows[0].seeds[i], v.paper);
      CheckSameAsRecipe(rows[3].seeds[i], v.gated);
    }
  }
}

// InvertedPendulum-v4: the paper's alternating pushes drop the pole on every seed, so the gated
// recipe fits a "balance" rollout on all five. Neither change alone passes the gate: STLSQ is
// refused on the balance data and best-subset on the alternating data; only both together pass.
// The cart-pole ablations check numbers only and take minutes under the sanitizers; the Pendulum
// one runs the same code there.
BOOST_AUTO_TEST_CASE(inverted_pendulum_ablation_needs_both_the_exploration_and_the_fitter,
                     *test_util::kNotSanitized) {
  const int seeds = 5;
  const std::vector<validation::AblationRow> rows =
      validation::RecipeAblation("InvertedPendulum-v4", seeds);
  // The training exploration (balance) differs from the paper's: two more rows.
  BOOST_TEST_REQUIRE(rows.size() == 6u);
  BOOST_TEST((rows[4].exploration == validation::AblationExploration::kTraining));
  BOOST_TEST(rows[4].policy == "balance");
  BOOST_TEST(!rows[4].same_as_paper);
  BOOST_TEST(rows[4].passed == 0);      // STLSQ alone on the training's balance data
  BOOST_TEST(rows[5].passed == seeds);  // best-subset on it
  BOOST_TEST(rows[0].policy == "alternating");
  BOOST_TEST(rows[2].policy == "balance");
  BOOST_TEST(!rows[2].same_as_paper);
  BOOST_TEST(rows[0].passed == 0);  // paper's exploration, STLSQ (the literal recipe)
  BOOST_TEST(rows[1].passed == 0);  // paper's exploration, best-subset
  BOOST_TEST(rows[2].passed == 0);  // balance, STLSQ
  BOOST_TEST(rows[3].passed == seeds);  // balance, best-subset (the gated recipe)
  for (const validation::AblationRow& row : rows) {
    BOOST_TEST(!row.median_max_coefficient_error.has_value());  // no exact model
    BOOST_TEST(row.median_nonzero == LowerMedianNonzero(row));
    int shortest = row.seeds.front().valid_horizon.value_or(0);
    for (const auto& s : row.seeds) {
      BOOST_TEST_REQUIRE(s.valid_horizon.has_value());  // every fit's error passes 5% at last
      shortest = std::min(shortest, *s.valid_horizon);
    }
    BOOST_TEST(row.min_horizon == shortest);
    BOOST_TEST(row.min_horizon <= row.median_horizon);
  }
  // The refused cells fail at once (horizon 1); the gated recipe holds the survival horizon (5).
  BOOST_TEST(rows[2].median_horizon == 1);
  BOOST_TEST(rows[3].min_horizon >= 5);
}

// CartPole-v1: the paper's alternating rollout outlives R = 30 steps on seeds 1-4 and the gated
// recipe keeps it there (balance on seed 0 only); best-subset passes the gate on the paper's own
// exploration on every seed, STLSQ on none, whichever the exploration (the training's balance on
// every seed included): the fitter decides here.
BOOST_AUTO_TEST_CASE(cartpole_ablation_is_decided_by_the_fitter, *test_util::kNotSanitized) {
  const int seeds = 5;
  const std::vector<validation::AblationRow> rows = validation::RecipeAblation("cartpole", seeds);
  BOOST_TEST_REQUIRE(rows.size() == 6u);
  BOOST_TEST(rows[0].passed == 0);
  BOOST_TEST(rows[1].passed == seeds);
  BOOST_TEST(rows[2].passed == 0);
  BOOST_TEST(rows[3].passed == seeds);
  // On the data the RL trainer explores (balance on every seed) too: STLSQ fails every seed,
  // best-subset passes every one.
  BOOST_TEST(rows[4].policy == "balance");
  BOOST_TEST(rows[4].passed == 0);
  BOOST_TEST(rows[5].passed == seeds);
  BOOST_TEST(rows[3].policy == "balance on 1 seed, alternating on 4 seeds");
  for (int i = 0; i < seeds; ++i) {
    validation::ValidationOptions options;
    options.seed = static_cast<std::uint64_t>(i);
    const validation::EnvValidation v = validation::ValidateEnv("cartpole", options);
    BOOST_TEST_CONTEXT("seed " << i) {
      BOOST_TEST(rows[3].seeds[i].policy == (i == 0 ? "balance" : "alternating"));
      CheckSameAsRecipe(rows[0].seeds[i], v.paper);
      CheckSameAsRecipe(rows[3].seeds[i], v.gated);
    }
  }
}

BOOST_AUTO_TEST_CASE(ablation_refuses_bad_arguments) {
  BOOST_CHECK_EXCEPTION(validation::RecipeAblation("pendulum", 0), std::invalid_argument,
                        MessageContains("seeds = 0"));
  BOOST_CHECK_EXCEPTION(validation::RecipeAblation("nosuch", 1), std::invalid_argument,
                        MessageContains("unknown env"));
  validation::ValidationOptions options;
  options.horizon_error = 0.0;
  BOOST_CHECK_EXCEPTION(validation::RecipeAblation("pendulum", 1, options), std::invalid_argument,
                        MessageContains("ValidationOptions::horizon_error"));
}

BOOST_AUTO_TEST_CASE(check_model_rejects_a_model_of_another_env) {
  const validation::EnvValidation v = validation::ValidateEnv("pendulum");
  BOOST_CHECK_EXCEPTION(validation::CheckModel(*v.gated.model, "mountaincar"),
                        std::invalid_argument, MessageContains("do not match"));
}

BOOST_AUTO_TEST_CASE(options_name_the_bad_field) {
  validation::ValidationOptions options;
  options.coefficient_tolerance = 0.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ValidationOptions::coefficient_tolerance"));
  options = {};
  options.horizon_error = 1.5;
  BOOST_CHECK_EXCEPTION(validation::ValidateEnv("pendulum", options), std::invalid_argument,
                        MessageContains("ValidationOptions::horizon_error"));
  BOOST_CHECK_EXCEPTION(validation::ValidateEnv("nosuch"), std::invalid_argument,
                        MessageContains("unknown env"));
}

BOOST_AUTO_TEST_SUITE_END()
