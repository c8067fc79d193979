#pragma once
// Event location and sliding for right-hand sides with discontinuities (OdeSystem::switch_dim()
// > 0): the mode bookkeeping that CvodeIntegrator (root finding), Rk4Integrator and the RK4
// windows of validation share.
//
// A switching function g_i(t, x, u) splits the state space into two sides; on each side f is the
// smooth function RhsInMode(s_i = ±1). Between events the mode s is fixed, so the solver only
// ever sees a smooth field. An event is a zero of one of the 2q event functions
//
//   side s_i = ±1:   r_{2i} = g_i, crossing towards the other side (direction −s_i); r_{2i+1} = 1
//   sliding:         r_{2i} = 1 − s_i*,  r_{2i+1} = 1 + s_i*  (both decreasing through 0)
//
// At a crossing of g_i the new mode follows from the normal velocities ġ± = ∇g_i·f(s_i = ±1)
// at the crossing point (Filippov 1988, ch. 2):
//   ġ+ > 0 and ġ− > 0: the flow crosses to side +1;   ġ+ < 0 and ġ− < 0: to side −1;
//   ġ+ <= 0 <= ġ−: both sides push towards the surface: sliding;
//   ġ+ > 0 > ġ− (both push away): the side opposite to the one it came from.
// On a sliding surface f is Filippov's convex combination, the one that keeps the state on the
// surface: s_i* solves ∇g_i·f(s) = 0 (for f affine in s_i, f = α f+ + (1 − α) f−, α = (1 + s*)/2).
// Coulomb friction is the case in point: with m v' = F − μ sign(v), g = v and |F| < μ, both sides
// push towards v = 0, s* = F/μ, and v' = 0 exactly: the mass sticks until |F| exceeds μ, where
// s* leaves [−1, 1] and the mass slips to that side. Several sliding surfaces at once solve their
// s* together by Newton's method on ∇g_S·f(s) = 0 (exact in one step when f is affine in s).
//
// Not modelled: ∂g/∂t and ∂g/∂u·u̇ in the normal velocities (zero for switching functions of the
// states under a held control, the case of every model here).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "integrators/ode.hpp"

namespace integrators {

/// The mode of every switching function of one system along one run.
class SwitchingModes {
 public:
  /// At most this many events within one sample interval; more is reported as a failure (a
  /// chattering model, e.g. a repulsive surface crossed back and forth).
  static constexpr long kMaxEventsPerInterval = 1000;

  explicit SwitchingModes(const OdeSystem& system);
  int size() const { return q_; }
  /// The number of event functions (2q).
  int num_event_functions() const { return 2 * q_; }

  /// Sets every mode at the run's start (t, x, u): the side sign(g_i), or where g_i = 0 exactly
  /// the side the flow leaves to, or sliding (the rule in the header comment).
  void Reset(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::VectorXd>& u);
  /// At a control change (t, x, new u): a sliding surface the new control pushes off is left to
  /// that side (s* outside [−1, 1]); a surface with g_i = 0 exactly is decided again. Nothing
  /// changes when u is the control of the last Reset or Update.
  void Update(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
              const Eigen::Ref<const Eigen::VectorXd>& u);
  /// After an event at (t, x, u): `fired` (size 2q, non-zero for the event functions that
  /// reached zero) says which; the modes change as the header comment says.
  void OnEvent(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
               const Eigen::Ref<const Eigen::VectorXd>& u, const int* fired);

  /// Puts x on its sliding surfaces: x ← x − g_i ∇g_i/|∇g_i|² for each sliding i (one Newton
  /// step, exact for a linear g such as g = v). An event is located to the solver's tolerance, so
  /// a stuck velocity would otherwise stay at ~1e-12 instead of 0. Returns true when x changed.
  bool ProjectOntoSurfaces(double t, Eigen::Ref<Eigen::VectorXd> x,
                           const Eigen::Ref<const Eigen::VectorXd>& u);

  /// f in the current mode, with the sliding values s* solved at (t, x, u).
  void Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> dxdt);
  /// ∂f/∂x in the current mode (the sliding values held; the system's JacobianInMode).
  void Jacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::MatrixXd> jacobian);
  /// The 2q event functions at (t, x, u), written to r.
  void EventFunctions(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                      const Eigen::Ref<const Eigen::VectorXd>& u, double* r);
  /// The direction in which each event function's zero counts (CVodeSetRootDirection): −1
  /// decreasing, +1 increasing. Valid until the modes change.
  const std::vector<int>& directions() const { return directions_; }
  /// True when event function j at value r_j counts as having crossed from the value before.
  bool Crossed(int j, double before, double after) const;

  /// s: ±1 per side, s* on a sliding surface (as of the last evaluation).
  const Eigen::VectorXd& mode() const { return mode_; }
  /// Whether surface i is sliding.
  bool sliding(int i) const { return state_[static_cast<std::size_t>(i)] == 0; }
  /// Evaluations of the system's RhsInMode so far (the sliding solves and decisions included).
  long rhs_evaluations() const { return evaluations_; }
  /// Events handled so far (crossings, sticks and slips).
  long events() const { return events_; }
  /// Changes with every change of the modes (Reset, Update, OnEvent): a key for caches of values
  /// that depend on them.
  long generation() const { return generation_; }
  /// True when (t, x, u) and (t2, x2, u2) are the same point for the caches: the same state and
  /// control bit for bit, and, unless the system is OdeSystem::time_invariant(), the same time
  /// to rounding (the end of one step and the start of the next are computed along different
  /// sums).
  bool SamePoint(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Eigen::Ref<const Eigen::VectorXd>& u, double t2,
                 const Eigen::Ref<const Eigen::VectorXd>& x2,
                 const Eigen::Ref<const Eigen::VectorXd>& u2) const {
    return x.size() == x2.size() && u.size() == u2.size() && (x.array() == x2.array()).all() &&
           (u.array() == u2.array()).all() &&
           (time_invariant_ || std::abs(t - t2) <= 1e-12 * std::max(std::abs(t), 1.0));
  }
  /// "v: stuck at t = 0.1234" style log of the last event (for messages and tests).
  /// Formatted on demand: OnEvent only records the switches (no stream per event, which would
  /// touch the global locale from every thread of the k-step windows).
  std::string last_event() const;

 private:
  // ġ_i = ∇g_i·f for every i, f evaluated in mode `mode`, with ∇g (dg_) as it is: the switching
  // functions do not depend on the mode, so ∇g is evaluated once per (t, x, u) by
  // UpdateSwitchJacobian and reused across the mode's trials.
  void NormalVelocities(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                        const Eigen::Ref<const Eigen::VectorXd>& u, const Eigen::VectorXd& mode,
                        Eigen::VectorXd& gdot);
  void UpdateSwitchJacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                            const Eigen::Ref<const Eigen::VectorXd>& u);
  // ġ_i with s_i = +1 and with s_i = −1 (the other entries of `mode` as they are; entry i is
  // left at −1); evaluates ∇g first.
  std::pair<double, double> SideVelocities(int i, double t,
                                           const Eigen::Ref<const Eigen::VectorXd>& x,
                                           const Eigen::Ref<const Eigen::VectorXd>& u,
                                           Eigen::VectorXd& mode);
  // The side or sliding state (+1, −1, 0) of surface i at (t, x, u) when g_i = 0 there; `from`
  // the side it came from (0: none).
  int Decide(int i, int from, double t, const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::VectorXd>& u);
  // Solves the sliding values into mode_ at (t, x, u); leaves f_ = f(mode_) when f_current_.
  // The last solve is cached (a stuck state repeats the same point at every stage and step).
  void SolveSliding(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                    const Eigen::Ref<const Eigen::VectorXd>& u);
  bool CacheHit(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u) const;
  void SetDirections();

  const OdeSystem& system_;
  int n_;
  int q_;
  bool time_invariant_;
  std::vector<int> state_;  // +1 / −1: that side; 0: sliding
  Eigen::VectorXd mode_;
  std::vector<int> directions_;
  std::vector<int> sliding_;  // indices of the sliding surfaces
  long events_ = 0;
  long evaluations_ = 0;
  long generation_ = 0;
  // The switches of the last OnEvent: surface, new state (+1, −1, 0 sliding), time.
  struct Switch {
    int surface;
    int next;
    double t;
  };
  std::vector<Switch> last_event_;
  // Scratch.
  Eigen::VectorXd g_, f_, gdot_, trial_;
  Eigen::MatrixXd dg_;
  bool f_current_ = false;  // f_ holds f at (cache point, mode_)
  // The point of the last sliding solve and the events count then.
  bool cache_valid_ = false;
  double cache_t_ = 0.0;
  long cache_events_ = -1;
  Eigen::VectorXd cache_x_, cache_u_, cache_mode_, cache_f_;
  Eigen::VectorXd last_u_;  // the control of the last Reset or Update
};

/// A system with switching functions in the current modes of `modes`: smooth between events, what
/// a solver integrates (Rhs and Jacobian are SwitchingModes::Rhs and ::Jacobian). Both must
/// outlive it.
class ModalSystem final : public OdeSystem {
 public:
  ModalSystem(const OdeSystem& system, SwitchingModes& modes) : system_(system), modes_(modes) {}
  int state_dim() const override { return system_.state_dim(); }
  int control_dim() const override { return system_.control_dim(); }
  void Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dxdt) const override {
    modes_.Rhs(t, x, u, dxdt);
  }
  bool has_jacobian() const override { return system_.has_jacobian(); }
  void Jacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u,
                Eigen::Ref<Eigen::MatrixXd> jacobian) const override {
    modes_.Jacobian(t, x, u, jacobian);
  }

 private:
  const OdeSystem& system_;
  SwitchingModes& modes_;
};

/// One RK4 step (Rk4Step) of length h from (t, x) with the control u held, in the current modes,
/// with event location: when an event function crosses within the step, the first crossing is
/// found by regula falsi safeguarded with bisection on the step length (each trial one RK4 step
/// from the start, to 1e-12 of h), the state is advanced to it, the modes change
/// (SwitchingModes::OnEvent), and the rest of the step is taken in the new mode. Returns false
/// when a stage was not finite or the interval had more than kMaxEventsPerInterval events
/// (x is then the state reached).
bool Rk4StepWithEvents(SwitchingModes& modes, double t, double h, Eigen::Ref<Eigen::VectorXd> x,
                       const Eigen::Ref<const Eigen::VectorXd>& u);

}  // namespace integrators
