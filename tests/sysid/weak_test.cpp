// Tests of sysid/weak.hpp: the test functions against closed forms, the weak rows against exact
// solutions, and weak fits of Lorenz and a forced oscillator at 0-20% measurement noise.
#include "sysid/weak.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <numbers>

#include "sysid/ensemble.hpp"
#include "sysid/fit.hpp"
#include "sysid/noisy_systems.hpp"
#include "test_util.hpp"

using noisy_systems::Score;
using test_util::MessageContains;

namespace {

// ∫ f over [c − r, c + r] by the trapezoidal rule on `n` intervals.
template <typename F>
double Trapezoid(F f, double a, double b, int n) {
  const double h = (b - a) / n;
  double sum = 0.5 * (f(a) + f(b));
  for (int i = 1; i < n; ++i) sum += f(a + i * h);
  return sum * h;
}

sysid::FitOptions WeakOptions(double threshold, double noise_threshold) {
  sysid::FitOptions options;
  options.weak = true;
  options.stlsq.threshold = threshold;
  options.stlsq.noise_threshold = noise_threshold;
  return options;
}

Score FitAndScore(const sysid::Trajectory& data, const std::string& library,
                  const sysid::FitOptions& options,
                  const std::vector<noisy_systems::TrueTerm>& truth) {
  const sysid::Library lib = sysid::LibraryFromSpec(library, data.state_names, data.control_names);
  return noisy_systems::ScoreModel(sysid::FitModel(data, lib, options).model, truth);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(weak)

BOOST_AUTO_TEST_CASE(the_test_functions_against_closed_forms) {
  for (int p : {2, 5, 8, 16}) {
    sysid::TestFunction phi;
    phi.center = 0.7;
    phi.radius = 0.3;
    phi.degree = p;
    const double a = phi.center - phi.radius, b = phi.center + phi.radius;
    BOOST_TEST_INFO("degree " << p);
    // ∫φ = r·√π·Γ(p+1)/Γ(p+3/2); for p = 2, 16/15·r exactly. The trapezoidal rule on 4000
    // intervals is exact to rounding here (φ is C^(p−1) at the ends; p = 2: error O(h⁴) ≈ 1e-14).
    const double quadrature = Trapezoid([&](double t) { return phi.Value(t); }, a, b, 4000);
    BOOST_TEST(std::abs(quadrature / phi.Integral() - 1.0) < 1e-11);
    if (p == 2) BOOST_TEST(std::abs(phi.Integral() - 16.0 / 15.0 * 0.3) < 1e-15);
    // φ' against a central difference (error h²·φ'''/6 ≈ 1e-8 relative at h = 1e-5).
    for (double t : {0.5, 0.66, 0.9}) {
      const double h = 1e-5;
      const double fd = (phi.Value(t + h) - phi.Value(t - h)) / (2 * h);
      BOOST_TEST(std::abs(phi.Derivative(t) - fd) < 1e-6 * (1.0 + std::abs(fd)));
    }
    // ∫φ(t)cos(ω(t − c))dt = ∫φ·Γ(ν+1)(2/(ωr))^ν J_ν(ωr), ν = p + 1/2 (the Bessel closed form).
    for (double omega : {0.5, 3.0, 20.0, 60.0}) {
      const double integral = Trapezoid(
          [&](double t) { return phi.Value(t) * std::cos(omega * (t - phi.center)); }, a, b, 20000);
      BOOST_TEST(std::abs(integral - phi.Integral() * phi.Response(omega)) < 1e-11,
                 "omega " << omega);
    }
    // Integration by parts with no boundary terms: −∫φ' sin(ωt) = ω∫φ cos(ωt)
    // = ω·∫φ·Response(ω)·cos(ωc) (φ is even about c).
    for (double omega : {1.0, 7.0}) {
      const double lhs = -Trapezoid([&](double t) { return phi.Derivative(t) * std::sin(omega * t); },
                                    a, b, 20000);
      const double rhs = omega * phi.Integral() * phi.Response(omega) * std::cos(omega * phi.center);
      // φ'·f is only C^(p−2) at the ends: for p = 2 the rule's error is O(h²) ≈ 1e-9.
      BOOST_TEST(std::abs(lhs - rhs) < (p == 2 ? 1e-8 : 1e-10));
    }
  }
  sysid::TestFunction phi;
  BOOST_TEST(phi.Response(0.0) == 1.0);
  BOOST_TEST(phi.Value(phi.center + phi.radius) == 0.0);
  BOOST_TEST(phi.Derivative(phi.center - 2.0) == 0.0);
}

BOOST_AUTO_TEST_CASE(the_automatic_radius_puts_the_response_at_the_corner) {
  const sysid::Trajectory data = noisy_systems::WithNoise(noisy_systems::Lorenz(), 0.05, 3);
  const sysid::NoiseEstimate noise = sysid::EstimateNoise(data);
  sysid::WeakFormOptions options;
  std::string reason;
  const double radius = sysid::ChooseWeakRadius(data, noise, options, &reason);
  BOOST_TEST_MESSAGE("radius " << radius << ": " << reason);
  sysid::TestFunction phi;
  phi.radius = radius;
  phi.degree = options.degree;
  const double corner = noise.corner_frequency.minCoeff();
  BOOST_TEST(std::abs(phi.Response(2 * std::numbers::pi * corner) - options.corner_response) < 1e-9);
  BOOST_TEST(reason.find("automatic") == 0);
  // A set radius is used as given; one longer than every episode is refused.
  options.radius = 0.4;
  BOOST_TEST(sysid::ChooseWeakRadius(data, noise, options, &reason) == 0.4);
  options.radius = 6.0;
  BOOST_CHECK_EXCEPTION(sysid::ChooseWeakRadius(data, noise, options), std::runtime_error,
                        MessageContains("longer than every episode"));
  // Clean data: the corner lies far up (where the spectrum meets RK4's and rounding's floor) and
  // the radius is short, but never below the sampling steps the quadrature needs.
  const sysid::Trajectory clean = noisy_systems::Lorenz();
  options.radius = 0.0;
  const sysid::NoiseEstimate clean_noise = sysid::EstimateNoise(clean);
  const double clean_radius = sysid::ChooseWeakRadius(clean, clean_noise, options, &reason);
  BOOST_TEST_MESSAGE("clean: " << reason);
  BOOST_TEST(clean_radius >= sysid::kMinRadiusSamples * 0.002 - 1e-15);
  BOOST_TEST(clean_radius < 0.5 * radius);
  phi.radius = clean_radius;
  if (clean_radius > sysid::kMinRadiusSamples * 0.002) {
    BOOST_TEST(std::abs(phi.Response(2 * std::numbers::pi * clean_noise.corner_frequency.minCoeff()) -
                        options.corner_response) < 1e-9);
  }
}

namespace {

// x' = −2x + 3u with u held over each sample of h seconds (jumping between 1 and −0.5 every
// 0.4 s), solved exactly interval by interval: x_{k+1} = e^{−2h}x_k + 1.5(1 − e^{−2h})u_k.
sysid::Trajectory HeldInputExact(double h) {
  const int n = static_cast<int>(std::lround(40.0 / h)) + 1;
  sysid::Trajectory data;
  data.source = "exact";
  data.state_names = {"x"};
  data.control_names = {"u"};
  sysid::Episode e;
  e.t = Eigen::VectorXd::LinSpaced(n, 0.0, h * (n - 1));
  e.x.resize(n, 1);
  e.u.resize(n, 1);
  e.x(0, 0) = 1.0;
  for (int k = 0; k < n; ++k) {
    e.u(k, 0) = std::fmod(e.t[k] + 1e-9, 0.8) < 0.4 ? 1.0 : -0.5;
    if (k + 1 < n) {
      e.x(k + 1, 0) = std::exp(-2 * h) * e.x(k, 0) + 1.5 * (1 - std::exp(-2 * h)) * e.u(k, 0);
    }
  }
  data.episodes.push_back(e);
  return data;
}

// The largest |design·ξ* − targets| relative to the largest target, the true ξ* = (−2, 3).
double WeakResidual(const sysid::Trajectory& data, integrators::ControlHold hold) {
  const sysid::Library library = sysid::Library::FromStrings({"x", "u"});
  sysid::WeakFormOptions options;
  options.radius = 1.0;
  options.hold = hold;
  const sysid::WeakSystem system = sysid::BuildWeakSystem(data, library, options);
  return (system.design * Eigen::Vector2d(-2.0, 3.0) - system.targets).cwiseAbs().maxCoeff() /
         system.targets.cwiseAbs().maxCoeff();
}

}  // namespace

BOOST_AUTO_TEST_CASE(the_weak_rows_of_an_exact_solution_hold_the_true_coefficients) {
  using integrators::ControlHold;
  const sysid::Trajectory coarse = HeldInputExact(0.05), fine = HeldInputExact(0.025);
  const double held_coarse = WeakResidual(coarse, ControlHold::kZeroOrder);
  const double held_fine = WeakResidual(fine, ControlHold::kZeroOrder);
  const double linear_coarse = WeakResidual(coarse, ControlHold::kLinear);
  const double linear_fine = WeakResidual(fine, ControlHold::kLinear);
  BOOST_TEST_MESSAGE("zoh " << held_coarse << " -> " << held_fine << ", linear " << linear_coarse
                            << " -> " << linear_fine);
  // Under the zero-order hold each interval is integrated with its own u_k, so only the
  // trapezoidal rule's O(h²) error on the smooth parts remains (of order (h·p/r)²/12 ≈ 1e-2 at
  // h = 0.05, r = 1, p = 8): halving h divides it by 4 (3.5 allows the higher-order terms).
  BOOST_TEST(held_coarse / held_fine > 3.5);
  BOOST_TEST(held_coarse < 0.05);
  // Treating the held input as linear smears each jump over an interval: a first-order error,
  // halved with h, and several times the zero-order hold's.
  BOOST_TEST(linear_coarse / linear_fine < 2.5);
  BOOST_TEST(linear_coarse > 5.0 * held_coarse);
  // Centres every r/4 from t₀ + r to t_end − r: (40 − 2)/0.25 + 1 = 153.
  sysid::WeakFormOptions options;
  options.radius = 1.0;
  const sysid::WeakSystem system =
      sysid::BuildWeakSystem(coarse, sysid::Library::FromStrings({"x", "u"}), options);
  BOOST_TEST(system.test_functions[0] == 153);
  BOOST_TEST(system.radius == 1.0);
  BOOST_TEST(system.radius_reason == "set: 1 s");
}

BOOST_AUTO_TEST_CASE(weak_and_strong_agree_on_clean_data) {
  const sysid::Trajectory data = noisy_systems::Lorenz();
  sysid::FitOptions strong;
  strong.derivative = sysid::ParseDerivativeSpec("fd4");
  strong.stlsq.threshold = 0.1;
  const sysid::Library library = sysid::LibraryFromSpec("poly:2", data.state_names, {});
  const sysid::FitResult s = sysid::FitModel(data, library, strong);
  const sysid::FitResult w = sysid::FitModel(data, library, WeakOptions(0.1, 0.0));
  const Score strong_score = noisy_systems::ScoreModel(s.model, noisy_systems::LorenzTruth());
  const Score weak_score = noisy_systems::ScoreModel(w.model, noisy_systems::LorenzTruth());
  BOOST_TEST(strong_score.support_right());
  BOOST_TEST(weak_score.support_right());
  // fd4's truncation error h⁴x⁽⁵⁾/30 ≈ 1e-7 relative limits the strong form; the weak form's
  // quadrature (radius 12 steps, degree 8) is exact to ~1e-10 and RK4's own error (~1e-9) is left.
  BOOST_TEST(strong_score.worst_relative < 1e-5);
  BOOST_TEST(weak_score.worst_relative < 1e-7);
  BOOST_TEST((s.model.coefficients() - w.model.coefficients()).cwiseAbs().maxCoeff() < 1e-4);
  BOOST_REQUIRE(w.weak.has_value());
  BOOST_TEST(w.num_samples == w.weak->design.rows());
  BOOST_TEST(w.r_squared.minCoeff() > 1.0 - 1e-12);
}

// The noise study of the README's table, in the test's own seeds: the weak form keeps the right
// support to 10% noise and beats the strong form (the automatic differentiator) from 5% on.
BOOST_AUTO_TEST_CASE(lorenz_at_zero_to_twenty_percent_noise) {
  const sysid::Trajectory clean = noisy_systems::Lorenz();
  // STLSQ's threshold 0.5 (a tenth of the smallest true coefficient's size class) together with
  // the noise-relative threshold of 3 standard errors.
  const sysid::FitOptions weak = WeakOptions(0.5, 3.0);
  sysid::FitOptions strong;
  strong.stlsq.threshold = 0.5;
  // Worst-coefficient bounds per level: the weak form's worst relative error grows linearly with
  // the noise (the −1 on y in y' is the hardest: y and x are nearly collinear). Over the 5 draws
  // of docs/results/noise_robustness.md it is at most 0.63x the level, this test's draw reaches
  // 0.96x at 10%; the bounds allow 1.5x, and the Frobenius error 0.1x the level (the 5 draws: at
  // most 0.055x).
  for (double level : {0.0, 0.01, 0.05, 0.1}) {
    const sysid::Trajectory data = noisy_systems::WithNoise(clean, level, 21);
    const Score w = FitAndScore(data, "poly:2", weak, noisy_systems::LorenzTruth());
    const Score s = FitAndScore(data, "poly:2", strong, noisy_systems::LorenzTruth());
    BOOST_TEST_MESSAGE("Lorenz " << level * 100 << "%: weak " << w.found << "/" << w.spurious
                                 << "/" << w.missed << " worst " << w.worst_relative << " F "
                                 << w.frobenius_relative << "; strong " << s.found << "/"
                                 << s.spurious << "/" << s.missed << " worst " << s.worst_relative
                                 << " F " << s.frobenius_relative);
    BOOST_TEST_INFO("noise " << level);
    BOOST_TEST(w.support_right());
    BOOST_TEST(w.worst_relative <= std::max(1e-7, 1.5 * level));
    BOOST_TEST(w.frobenius_relative <= std::max(1e-8, 0.1 * level));
    if (level >= 0.05) BOOST_TEST(w.frobenius_relative < s.frobenius_relative);
  }
  // 20%: the support may lose the −1 on y (3 of the docs' 5 draws keep every term), but the weak
  // form stays within 10% in the Frobenius norm (the docs' draws: median 1.4%, 10.4% for one
  // that lost the term; this draw 2.1%), several times closer than the strong form.
  const sysid::Trajectory data = noisy_systems::WithNoise(clean, 0.2, 21);
  const Score w = FitAndScore(data, "poly:2", weak, noisy_systems::LorenzTruth());
  const Score s = FitAndScore(data, "poly:2", strong, noisy_systems::LorenzTruth());
  BOOST_TEST_MESSAGE("Lorenz 20%: weak F " << w.frobenius_relative << ", strong F "
                                           << s.frobenius_relative);
  BOOST_TEST(w.frobenius_relative < 0.10);
  BOOST_TEST(s.frobenius_relative > 5.0 * w.frobenius_relative);
}

BOOST_AUTO_TEST_CASE(a_forced_oscillator_with_control_at_zero_to_twenty_percent_noise) {
  const sysid::Trajectory clean = noisy_systems::ForcedOscillator();
  const sysid::FitOptions weak = WeakOptions(0.1, 3.0);
  for (double level : {0.0, 0.01, 0.05, 0.1, 0.2}) {
    const sysid::Trajectory data = noisy_systems::WithNoise(clean, level, 8);
    const Score w = FitAndScore(data, "poly:2", weak, noisy_systems::OscillatorTruth());
    BOOST_TEST_MESSAGE("oscillator " << level * 100 << "%: weak " << w.found << "/" << w.spurious
                                     << "/" << w.missed << " worst " << w.worst_relative);
    BOOST_TEST_INFO("noise " << level);
    BOOST_TEST(w.support_right());
    // Clean: the zero-order-hold quadrature's O(h²) error (h = 0.01 s) is what remains.
    // Noisy: about linear in the level, at most 0.22x of it over the docs' 5 draws (0.13x at
    // 10-20%); 1x allowed.
    BOOST_TEST(w.worst_relative <= std::max(2e-3, 1.0 * level));
  }
}

BOOST_AUTO_TEST_CASE(non_uniform_times_are_integrated_on_their_own_steps) {
  // Every interior time shifted by up to 10% of the step (seeded) and Lorenz simulated on those
  // times: the trapezoidal weights use the actual steps, so the fit keeps second-order
  // accuracy, errors of order (0.002 s)²·|x'''|/|x'| ≈ 1e-5.
  sysid::Trajectory data = noisy_systems::Lorenz();
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> jitter(-0.1, 0.1);
  const integrators::FunctionOde lorenz = noisy_systems::LorenzOde();
  integrators::Rk4Options rk4;
  rk4.max_step = 0.002 / 8.0;
  for (sysid::Episode& e : data.episodes) {
    for (Eigen::Index k = 1; k + 1 < e.t.size(); ++k) e.t[k] += 0.002 * jitter(rng);
    const Eigen::VectorXd x0 = e.x.row(0).transpose();
    e.x = integrators::Rk4Integrator(rk4).Integrate(lorenz, x0, e.t, e.u).states;
  }
  const sysid::FitResult fit = sysid::FitModel(
      data, sysid::LibraryFromSpec("poly:2", data.state_names, {}), WeakOptions(0.1, 0.0));
  const Score score = noisy_systems::ScoreModel(fit.model, noisy_systems::LorenzTruth());
  BOOST_TEST(score.support_right());
  BOOST_TEST(score.worst_relative < 1e-4, score.worst_relative);
}

BOOST_AUTO_TEST_CASE(normalize_ensemble_and_best_subset_run_on_the_weak_rows) {
  const sysid::Trajectory data = noisy_systems::WithNoise(noisy_systems::Lorenz(), 0.01, 2);
  const sysid::Library library = sysid::LibraryFromSpec("poly:2", data.state_names, {});
  sysid::FitOptions normalized = WeakOptions(0.01, 0.0);
  normalized.stlsq.normalize_columns = true;
  BOOST_TEST(noisy_systems::ScoreModel(sysid::FitModel(data, library, normalized).model,
                                       noisy_systems::LorenzTruth())
                 .support_right());
  sysid::FitOptions subset = WeakOptions(0.1, 0.0);
  subset.method = sysid::FitMethod::kBestSubset;
  subset.subset.threshold = 0.1;
  const sysid::SparseModel selected = sysid::FitModel(data, library, subset).model;
  BOOST_TEST(noisy_systems::ScoreModel(selected, noisy_systems::LorenzTruth()).support_right(),
             selected.Equations());
  sysid::EnsembleOptions bagging;
  bagging.num_models = 10;
  bagging.seed = 3;
  const sysid::EnsembleResult ensemble =
      sysid::FitEnsemble(data, library, WeakOptions(0.5, 3.0), bagging);
  BOOST_TEST(noisy_systems::ScoreModel(ensemble.model, noisy_systems::LorenzTruth()).support_right());
  // Every true term is in every bootstrap model.
  for (const noisy_systems::TrueTerm& t : noisy_systems::LorenzTruth()) {
    BOOST_TEST(ensemble.inclusion(library.IndexOf(t.term), t.state) == 1.0);
  }
}

BOOST_AUTO_TEST_CASE(what_the_weak_form_refuses) {
  const sysid::Trajectory data = noisy_systems::Lorenz();
  const sysid::Library library = sysid::LibraryFromSpec("poly:2", data.state_names, {});
  sysid::FitOptions discrete = WeakOptions(0.1, 0.0);
  discrete.time = sysid::TimeKind::kDiscrete;
  BOOST_CHECK_EXCEPTION(sysid::FitModel(data, library, discrete), std::invalid_argument,
                        MessageContains("--weak"));
  std::vector<Eigen::MatrixXd> given;
  for (const sysid::Episode& e : data.episodes) given.push_back(e.x);
  BOOST_CHECK_EXCEPTION(sysid::FitModel(data, library, WeakOptions(0.1, 0.0), &given),
                        std::invalid_argument, MessageContains("given derivative columns"));
  sysid::Trajectory short_data = data;
  for (sysid::Episode& e : short_data.episodes) {
    e.t.conservativeResize(10);
    e.x.conservativeResize(10, 3);
    e.u.conservativeResize(10, 0);
  }
  BOOST_CHECK_EXCEPTION(sysid::FitModel(short_data, library, WeakOptions(0.1, 0.0)),
                        std::runtime_error, MessageContains("shorter than 2r"));
  // One long and one short episode: the short one is skipped with a warning.
  sysid::Trajectory mixed = data;
  mixed.episodes[1] = short_data.episodes[1];
  const sysid::FitResult fit = sysid::FitModel(mixed, library, WeakOptions(0.1, 0.0));
  BOOST_REQUIRE(fit.weak.has_value());
  BOOST_TEST(fit.weak->skipped_episodes == 1);
  BOOST_TEST(fit.weak->test_functions[1] == 0);
  bool warned = false;
  for (const std::string& w : fit.warnings) warned |= w.find("were not used") != std::string::npos;
  BOOST_TEST(warned);
  sysid::WeakFormOptions bad;
  bad.degree = 1;
  BOOST_CHECK_EXCEPTION(bad.Validate(), std::invalid_argument, MessageContains("degree"));
  bad = {};
  bad.corner_response = 1.0;
  BOOST_CHECK_EXCEPTION(bad.Validate(), std::invalid_argument, MessageContains("corner_response"));
}

BOOST_AUTO_TEST_SUITE_END()
