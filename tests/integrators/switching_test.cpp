// Tests of integrators/switching.hpp: a mass with Coulomb friction under a held force that is
// sometimes below and sometimes above the friction level, against its exact piecewise solution
// (computed here, independently of the integrators); sticking at rest from the start; slipping off
// when the force grows during a run; a saturation and a dead zone (abs terms: continuous, kinked)
// against their closed forms; CVODE, RK4 and
// the automatic choice; a chattering (repulsive) surface reported, not looped on.

#include "integrators/switching.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <vector>

#include "integrators/adaptive.hpp"
#include "integrators/cvode.hpp"
#include "integrators/rk4.hpp"
#include "exact_coulomb.hpp"

namespace {

using integrators::SimulationResult;
using ConstRef = Eigen::Ref<const Eigen::VectorXd>;
using VectorRef = Eigen::Ref<Eigen::VectorXd>;

// x' = v,  m v' = F − μ sign(v) − c v  (F the control, held over each sample; c >= 0 viscous).
// One switching function, g = v.
class CoulombMass final : public integrators::OdeSystem {
 public:
  CoulombMass(double mass, double friction, double viscous = 0.0, bool time_invariant = false)
      : mass_(mass), friction_(friction), viscous_(viscous), time_invariant_(time_invariant) {}
  int state_dim() const override { return 2; }
  bool time_invariant() const override { return time_invariant_; }
  int control_dim() const override { return 1; }
  void Rhs(double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) const override {
    const double s = x[1] > 0.0 ? 1.0 : x[1] < 0.0 ? -1.0 : 0.0;
    dxdt[0] = x[1];
    dxdt[1] = (u[0] - friction_ * s - viscous_ * x[1]) / mass_;
  }
  int switch_dim() const override { return 1; }
  void Switches(double, const ConstRef& x, const ConstRef&, VectorRef g) const override {
    g[0] = x[1];
  }
  void RhsInMode(double, const ConstRef& x, const ConstRef& u, const ConstRef& mode,
                 VectorRef dxdt) const override {
    dxdt[0] = x[1];
    dxdt[1] = (u[0] - friction_ * mode[0] - viscous_ * x[1]) / mass_;
  }

 private:
  double mass_, friction_, viscous_;
  bool time_invariant_;
};

using test_util::ExactCoulomb;

// The force of test_util::CoulombDrive.
void Drive(Eigen::VectorXd& times, Eigen::MatrixXd& controls) { test_util::CoulombDrive(times, controls); }

integrators::AdaptiveOptions Tight() {
  integrators::AdaptiveOptions options;
  options.relative_tolerance = 1e-11;
  options.absolute_tolerance = 1e-12;
  return options;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(switching)

BOOST_AUTO_TEST_CASE(coulomb_friction_matches_the_exact_piecewise_solution) {
  const CoulombMass system(2.0, 1.0);
  Eigen::VectorXd times;
  Eigen::MatrixXd controls;
  Drive(times, controls);
  const Eigen::MatrixXd exact = ExactCoulomb(2.0, 1.0, times, controls.col(0), 0.0, 0.0);
  // The drive does both: some intervals stuck at v = 0, some slipping.
  long stuck = 0;
  for (Eigen::Index k = 1; k < exact.rows(); ++k) stuck += exact(k, 1) == 0.0;
  BOOST_TEST_REQUIRE(stuck > 10);
  BOOST_TEST_REQUIRE(stuck < exact.rows() - 20);

  const SimulationResult automatic =
      integrators::AdaptiveIntegrator(Tight()).Integrate(system, Eigen::Vector2d(0, 0), times,
                                                         controls);
  BOOST_TEST_REQUIRE(automatic.ok(), automatic.message);
  BOOST_TEST(automatic.method == "adams");
  BOOST_TEST(automatic.method_reason.find("event location") != std::string::npos);
  // rtol 1e-11 over 10 s of O(1) motion, with about 60 events located to CVODE's root tolerance:
  // 1e-7 leaves two orders of magnitude for the accumulated local errors.
  const double cvode_error = (automatic.states - exact).cwiseAbs().maxCoeff();
  BOOST_TEST(cvode_error < 1e-7, "CVODE with events: max error " << cvode_error);
  // Stuck samples are exactly stuck: v' = 0 on the sliding surface, up to roundoff.
  for (Eigen::Index k = 1; k < exact.rows(); ++k) {
    if (exact(k, 1) == 0.0 && exact(k - 1, 1) == 0.0) {
      BOOST_TEST(std::abs(automatic.states(k, 1)) < 1e-12, "sample " << k);
    }
  }

  // RK4 with events: the exact solution is piecewise quadratic in x and linear in v, which RK4
  // integrates exactly, so only the event times' precision (1e-12 of a step) and roundoff remain.
  integrators::Rk4Options rk4;
  rk4.max_step = 0.01;
  const SimulationResult fixed =
      integrators::Rk4Integrator(rk4).Integrate(system, Eigen::Vector2d(0, 0), times, controls);
  BOOST_TEST_REQUIRE(fixed.ok(), fixed.message);
  const double rk4_error = (fixed.states - exact).cwiseAbs().maxCoeff();
  BOOST_TEST(rk4_error < 1e-9, "RK4 with events: max error " << rk4_error);

  // ERK requested: ERKStep's root finding locates the same events (Dormand–Prince 5(4) at rtol
  // 1e-11: the same 1e-7 bound as CVODE), and stuck samples stay stuck.
  integrators::AdaptiveOptions erk = Tight();
  erk.method = integrators::AdaptiveOptions::Method::kErk;
  const SimulationResult explicit_run =
      integrators::AdaptiveIntegrator(erk).Integrate(system, Eigen::Vector2d(0, 0), times,
                                                     controls);
  BOOST_TEST_REQUIRE(explicit_run.ok(), explicit_run.message);
  BOOST_TEST(explicit_run.method == "erk");
  const double erk_error = (explicit_run.states - exact).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("max error: CVODE " << cvode_error << " (" << automatic.rhs_evaluations
                                         << " evaluations), ERK " << erk_error << " ("
                                         << explicit_run.rhs_evaluations << "), RK4 " << rk4_error);
  BOOST_TEST(erk_error < 1e-7, "ERK with events: max error " << erk_error);
  for (Eigen::Index k = 1; k < exact.rows(); ++k) {
    if (exact(k, 1) == 0.0 && exact(k - 1, 1) == 0.0) {
      BOOST_TEST(std::abs(explicit_run.states(k, 1)) < 1e-12, "sample " << k);
    }
  }
  // Without events ERK would chatter at v = 0; with them it costs no more than CVODE's run.
  BOOST_TEST(explicit_run.rhs_evaluations < 5 * automatic.rhs_evaluations);
}

BOOST_AUTO_TEST_CASE(a_mass_at_rest_sticks_until_the_force_exceeds_friction) {
  const CoulombMass system(1.0, 1.0);
  // F = 0.5 for 1 s (stuck), then 1.5 (slips at t = 1 with a = 0.5).
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(21, 0.0, 2.0);
  Eigen::MatrixXd controls(21, 1);
  for (int k = 0; k < 21; ++k) controls(k, 0) = times[k] < 1.0 - 1e-9 ? 0.5 : 1.5;
  const SimulationResult run =
      integrators::CvodeIntegrator(integrators::CvodeOptions{}).Integrate(system, Eigen::Vector2d(0.3, 0.0), times, controls);
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  for (int k = 0; k <= 10; ++k) {
    BOOST_TEST(run.states(k, 0) == 0.3);
    BOOST_TEST(run.states(k, 1) == 0.0);
  }
  // After t = 1: v = 0.5 (t − 1), x = 0.3 + 0.25 (t − 1)²; CVODE's default tolerances (1e-8).
  for (int k = 11; k < 21; ++k) {
    const double tau = times[k] - 1.0;
    BOOST_TEST(std::abs(run.states(k, 1) - 0.5 * tau) < 1e-7);
    BOOST_TEST(std::abs(run.states(k, 0) - (0.3 + 0.25 * tau * tau)) < 1e-7);
  }
}

BOOST_AUTO_TEST_CASE(a_time_invariant_stuck_state_is_solved_once_not_at_every_stage) {
  // A mass stuck by friction (|F| = 0.5 < μ = 1) repeats the same (x, u) at every RK4 stage.
  // Declared time invariant, the sliding solve is cached across stages and steps: the same
  // states to the bit with a fixed number of evaluations instead of a few per stage.
  const auto run = [](bool time_invariant, long& evaluations) {
    const CoulombMass system(1.0, 1.0, 0.2, time_invariant);
    integrators::SwitchingModes modes(system);
    Eigen::VectorXd x(2);
    x << 0.3, 0.0;
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.5);
    modes.Reset(0.0, x, u);
    std::vector<double> states;
    for (int k = 0; k < 200; ++k) {
      BOOST_TEST_REQUIRE(integrators::Rk4StepWithEvents(modes, 1e-3 * k, 1e-3, x, u));
      states.push_back(x[0]);
      states.push_back(x[1]);
    }
    BOOST_TEST(modes.sliding(0));
    evaluations = modes.rhs_evaluations();
    return states;
  };
  long plain = 0, invariant = 0;
  const std::vector<double> a = run(false, plain);
  const std::vector<double> b = run(true, invariant);
  BOOST_TEST(a == b);  // bit for bit: f does not depend on t
  BOOST_TEST(a[398] == 0.3);
  BOOST_TEST(a[399] == 0.0);
  // Time-dependent: each step has two new stage times (the middle, shared by k2 and k3, and the
  // end, which the next step starts from), each a solve of 3 evaluations (the two side velocities
  // and the check): at least 2·3·200. Time invariant: Reset's decision at g = 0 (2 side
  // velocities) and one solve (3), cached from then on.
  BOOST_TEST(plain >= 1200);
  BOOST_TEST(invariant <= 5);
}

BOOST_AUTO_TEST_CASE(a_damped_mass_stops_in_finite_time_and_stays) {
  // With viscous damping as well, a mass coasting from v0 = 1 under F = 0 stops in finite time
  // (through the friction) at t* = (m/c) ln(1 + c v0/μ) and stays.
  const double m = 1.0, mu = 1.0, c = 0.5;
  const CoulombMass system(m, mu, c);
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(41, 0.0, 4.0);
  const Eigen::MatrixXd controls = Eigen::MatrixXd::Zero(41, 1);
  const SimulationResult run = integrators::AdaptiveIntegrator(Tight()).Integrate(
      system, Eigen::Vector2d(0.0, 1.0), times, controls);
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  const double t_stop = (m / c) * std::log(1.0 + c * 1.0 / mu);
  // v(t) = (v0 + μ/c) e^{−ct/m} − μ/c before the stop; x the integral of it.
  const double x_stop =
      (1.0 + mu / c) * (m / c) * (1.0 - std::exp(-c * t_stop / m)) - (mu / c) * t_stop;
  for (Eigen::Index k = 0; k < times.size(); ++k) {
    const double t = times[k];
    if (t < t_stop) {
      const double v = (1.0 + mu / c) * std::exp(-c * t / m) - mu / c;
      BOOST_TEST(std::abs(run.states(k, 1) - v) < 1e-8);
    } else {
      BOOST_TEST(std::abs(run.states(k, 1)) < 1e-12);
      BOOST_TEST(std::abs(run.states(k, 0) - x_stop) < 1e-8);
    }
  }
}

BOOST_AUTO_TEST_CASE(the_modes_follow_filippovs_rule) {
  const CoulombMass system(1.0, 1.0);
  integrators::SwitchingModes modes(system);
  BOOST_TEST(modes.size() == 1);
  BOOST_TEST(modes.num_event_functions() == 2);
  const Eigen::Vector2d rest(0.0, 0.0);
  Eigen::VectorXd u(1);
  // Below friction at rest: sliding with s* = F/μ, v' = 0.
  u << 0.4;
  modes.Reset(0.0, rest, u);
  BOOST_TEST(modes.sliding(0));
  Eigen::Vector2d f;
  modes.Rhs(0.0, rest, u, f);
  BOOST_TEST(std::abs(modes.mode()[0] - 0.4) < 1e-14);
  BOOST_TEST(std::abs(f[1]) < 1e-15);
  // The control grows past the friction level: Update leaves the surface to side +1.
  u << 1.2;
  modes.Update(0.1, rest, u);
  BOOST_TEST(!modes.sliding(0));
  BOOST_TEST(modes.mode()[0] == 1.0);
  modes.Rhs(0.1, rest, u, f);
  BOOST_TEST(std::abs(f[1] - 0.2) < 1e-15);
  // Moving: the side of the velocity, the event a decreasing crossing of g = v.
  const Eigen::Vector2d moving(0.0, -0.3);
  modes.Reset(0.0, moving, u);
  BOOST_TEST(modes.mode()[0] == -1.0);
  BOOST_TEST(modes.directions()[0] == 1);
  double r[2];
  modes.EventFunctions(0.0, moving, u, r);
  BOOST_TEST(r[0] == -0.3);
}

BOOST_AUTO_TEST_CASE(a_saturation_of_abs_terms_is_integrated_to_its_kinks) {
  // x' = −sat(x), the saturation written with abs terms, sat(x) = (|x + 1| − |x − 1|)/2 (two
  // switching functions, x − 1 and x + 1; f is continuous with kinks). From x0 = 3: x' = −1 until
  // x = 1 at t = 2, then x' = −x, x = e^{−(t − 2)}.
  class Saturation final : public integrators::OdeSystem {
   public:
    int state_dim() const override { return 1; }
    void Rhs(double, const ConstRef& x, const ConstRef&, VectorRef dxdt) const override {
      dxdt[0] = 0.5 * (std::abs(x[0] - 1.0) - std::abs(x[0] + 1.0));
    }
    int switch_dim() const override { return 2; }
    void Switches(double, const ConstRef& x, const ConstRef&, VectorRef g) const override {
      g << x[0] - 1.0, x[0] + 1.0;
    }
    void RhsInMode(double, const ConstRef& x, const ConstRef&, const ConstRef& mode,
                   VectorRef dxdt) const override {
      dxdt[0] = 0.5 * (mode[0] * (x[0] - 1.0) - mode[1] * (x[0] + 1.0));
    }
  } system;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(31, 0.0, 3.0);
  const SimulationResult run = integrators::AdaptiveIntegrator(Tight()).Integrate(
      system, Eigen::VectorXd::Constant(1, 3.0), times, Eigen::MatrixXd(31, 0));
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  for (Eigen::Index k = 0; k < times.size(); ++k) {
    const double t = times[k];
    const double exact = t <= 2.0 ? 3.0 - t : std::exp(-(t - 2.0));
    BOOST_TEST(std::abs(run.states(k, 0) - exact) < 1e-9, "t = " << t);
  }
}

BOOST_AUTO_TEST_CASE(a_dead_zone_of_abs_terms_is_integrated_through_both_kinks) {
  // x' = −2 dz(x) − 0.5 with the dead zone dz(x) = x − (|x + 1| − |x − 1|)/2 (0 on [−1, 1], x ∓ 1
  // outside; switching functions x − 1 and x + 1). From x0 = 3: x = 0.75 + 2.25 e^{−2t} until
  // x = 1 at t1 = ln(9)/2; x = 1 − 0.5 (t − t1) across the dead zone until x = −1 at t2 = t1 + 4;
  // then x = −1.25 + 0.25 e^{−2(t − t2)}.
  class DeadZone final : public integrators::OdeSystem {
   public:
    int state_dim() const override { return 1; }
    void Rhs(double, const ConstRef& x, const ConstRef&, VectorRef dxdt) const override {
      dxdt[0] = -2.0 * (x[0] - 0.5 * (std::abs(x[0] + 1.0) - std::abs(x[0] - 1.0))) - 0.5;
    }
    int switch_dim() const override { return 2; }
    void Switches(double, const ConstRef& x, const ConstRef&, VectorRef g) const override {
      g << x[0] - 1.0, x[0] + 1.0;
    }
    void RhsInMode(double, const ConstRef& x, const ConstRef&, const ConstRef& mode,
                   VectorRef dxdt) const override {
      dxdt[0] = -2.0 * (x[0] - 0.5 * (mode[1] * (x[0] + 1.0) - mode[0] * (x[0] - 1.0))) - 0.5;
    }
  } system;
  const double t1 = 0.5 * std::log(9.0), t2 = t1 + 4.0;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(61, 0.0, 6.0);
  const auto exact = [&](double t) {
    if (t <= t1) return 0.75 + 2.25 * std::exp(-2.0 * t);
    if (t <= t2) return 1.0 - 0.5 * (t - t1);
    return -1.25 + 0.25 * std::exp(-2.0 * (t - t2));
  };
  const SimulationResult run = integrators::AdaptiveIntegrator(Tight()).Integrate(
      system, Eigen::VectorXd::Constant(1, 3.0), times, Eigen::MatrixXd(61, 0));
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  BOOST_TEST(run.method_reason.find("event location") != std::string::npos);
  // rtol 1e-11 over O(1) values with two located kinks (Tight()).
  for (Eigen::Index k = 0; k < times.size(); ++k) {
    BOOST_TEST(std::abs(run.states(k, 0) - exact(times[k])) < 1e-9, "t = " << times[k]);
  }
  // RK4 with events, 10 steps per sample: exact on the linear piece, O(h⁴) on the exponentials.
  integrators::Rk4Options rk4;
  rk4.max_step = 0.01;
  const SimulationResult fixed = integrators::Rk4Integrator(rk4).Integrate(
      system, Eigen::VectorXd::Constant(1, 3.0), times, Eigen::MatrixXd(61, 0));
  BOOST_TEST_REQUIRE(fixed.ok(), fixed.message);
  for (Eigen::Index k = 0; k < times.size(); ++k) {
    // The local error of RK4 on e^{−2t} with h = 0.01 is about (2h)⁵/120 ≈ 3e-11 per step.
    BOOST_TEST(std::abs(fixed.states(k, 0) - exact(times[k])) < 1e-8, "t = " << times[k]);
  }
}

BOOST_AUTO_TEST_CASE(a_repulsive_surface_is_crossed_not_looped_on) {
  // x' = sign(x) + 0.5 from x0 = 0: the flow leaves the surface on both sides (x' = 1.5 above,
  // −0.5 below), a repulsive surface; the rule picks side +1, so x = 1.5 t.
  class Repulsive final : public integrators::OdeSystem {
   public:
    int state_dim() const override { return 1; }
    void Rhs(double, const ConstRef& x, const ConstRef&, VectorRef dxdt) const override {
      dxdt[0] = (x[0] > 0 ? 1.0 : x[0] < 0 ? -1.0 : 0.0) + 0.5;
    }
    int switch_dim() const override { return 1; }
    void Switches(double, const ConstRef& x, const ConstRef&, VectorRef g) const override {
      g[0] = x[0];
    }
    void RhsInMode(double, const ConstRef&, const ConstRef&, const ConstRef& mode,
                   VectorRef dxdt) const override {
      dxdt[0] = mode[0] + 0.5;
    }
  } system;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(11, 0.0, 1.0);
  const SimulationResult run = integrators::AdaptiveIntegrator(Tight()).Integrate(
      system, Eigen::VectorXd::Zero(1), times, Eigen::MatrixXd(11, 0));
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  BOOST_TEST(std::abs(run.states(10, 0) - 1.5) < 1e-9);
}

BOOST_AUTO_TEST_SUITE_END()
