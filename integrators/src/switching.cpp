#include "integrators/switching.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "integrators/rk4.hpp"

namespace integrators {

SwitchingModes::SwitchingModes(const OdeSystem& system)
    : system_(system),
      n_(system.state_dim()),
      q_(system.switch_dim()),
      time_invariant_(system.time_invariant()),
      state_(static_cast<std::size_t>(q_), 1),
      mode_(Eigen::VectorXd::Ones(q_)),
      directions_(static_cast<std::size_t>(2 * q_), -1),
      g_(q_),
      f_(n_),
      gdot_(q_),
      trial_(q_),
      dg_(q_, n_) {
  last_event_.reserve(static_cast<std::size_t>(q_));
  SetDirections();
}

void SwitchingModes::NormalVelocities(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                                      const Eigen::Ref<const Eigen::VectorXd>& u,
                                      const Eigen::VectorXd& mode, Eigen::VectorXd& gdot) {
  system_.RhsInMode(t, x, u, mode, f_);
  ++evaluations_;
  gdot.noalias() = dg_ * f_;
}

void SwitchingModes::UpdateSwitchJacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                                          const Eigen::Ref<const Eigen::VectorXd>& u) {
  system_.SwitchJacobian(t, x, u, dg_);
}

std::pair<double, double> SwitchingModes::SideVelocities(int i, double t,
                                                         const Eigen::Ref<const Eigen::VectorXd>& x,
                                                         const Eigen::Ref<const Eigen::VectorXd>& u,
                                                         Eigen::VectorXd& mode) {
  UpdateSwitchJacobian(t, x, u);
  mode[i] = 1.0;
  NormalVelocities(t, x, u, mode, gdot_);
  const double plus = gdot_[i];
  mode[i] = -1.0;
  NormalVelocities(t, x, u, mode, gdot_);
  return {plus, gdot_[i]};
}

int SwitchingModes::Decide(int i, int from, double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                           const Eigen::Ref<const Eigen::VectorXd>& u) {
  // The other surfaces as they are (their sliding values solved first).
  SolveSliding(t, x, u);
  trial_ = mode_;
  const auto [plus, minus] = SideVelocities(i, t, x, u, trial_);
  if (plus > 0.0 && minus > 0.0) return 1;
  if (plus < 0.0 && minus < 0.0) return -1;
  if (plus <= 0.0 && minus >= 0.0) return 0;
  return from != 0 ? -from : 1;  // repulsive: carry on across it
}

void SwitchingModes::SolveSliding(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                                  const Eigen::Ref<const Eigen::VectorXd>& u) {
  const int p = static_cast<int>(sliding_.size());
  f_current_ = false;
  if (p == 0) return;
  if (CacheHit(t, x, u)) {
    mode_ = cache_mode_;
    f_ = cache_f_;
    f_current_ = true;
    return;
  }
  const auto remember = [&] {
    cache_valid_ = true;
    cache_t_ = t;
    cache_events_ = events_;
    cache_x_ = x;
    cache_u_ = u;
    cache_mode_ = mode_;
    cache_f_ = f_;
    f_current_ = true;
  };
  if (p == 1) {
    // One surface: the secant through s = ±1 (exact when f is affine in s), then Newton steps
    // with the secant slope while the residual is not negligible.
    const int i = sliding_.front();
    const double saved = mode_[i];
    const auto [plus, minus] = SideVelocities(i, t, x, u, mode_);
    const double slope = 0.5 * (plus - minus);
    if (!(slope != 0.0) || !std::isfinite(slope)) {
      mode_[i] = saved;  // tangent flow: keep the last value
      return;
    }
    mode_[i] = -1.0 - minus / slope;
    for (int iteration = 0; iteration < 3; ++iteration) {
      NormalVelocities(t, x, u, mode_, gdot_);
      const double scale = f_.cwiseAbs().maxCoeff();
      if (std::abs(gdot_[i]) <= 1e-13 * std::max({std::abs(plus), std::abs(minus), scale})) {
        // f_ is f at the solved mode; its normal component, rounding only, is removed, so that
        // a state on g = v keeps v exactly (v' = 0 to the bit) and stays on the surface.
        const double norm = dg_.row(i).squaredNorm();
        if (norm > 0.0) f_ -= (dg_.row(i).dot(f_) / norm) * dg_.row(i).transpose();
        remember();
        return;
      }
      mode_[i] -= gdot_[i] / slope;
    }
    return;
  }
  // Newton's method on r(s_S) = ∇g_S·f(s) = 0 from the previous values, with the Jacobian by
  // differences of step 1 (exact when f is affine in s, which makes one iteration exact).
  UpdateSwitchJacobian(t, x, u);
  Eigen::VectorXd residual(p), shifted(p);
  Eigen::MatrixXd jacobian(p, p);
  for (int iteration = 0; iteration < 4; ++iteration) {
    NormalVelocities(t, x, u, mode_, gdot_);
    for (int a = 0; a < p; ++a) residual[a] = gdot_[sliding_[static_cast<std::size_t>(a)]];
    const double scale = f_.cwiseAbs().maxCoeff();
    if (iteration > 0 && residual.cwiseAbs().maxCoeff() <= 1e-13 * std::max(scale, 1e-300)) break;
    for (int b = 0; b < p; ++b) {
      const int i = sliding_[static_cast<std::size_t>(b)];
      const double step = mode_[i] > 0.0 ? -1.0 : 1.0;
      const double saved = mode_[i];
      mode_[i] = saved + step;
      NormalVelocities(t, x, u, mode_, gdot_);
      mode_[i] = saved;
      for (int a = 0; a < p; ++a) {
        jacobian(a, b) = (gdot_[sliding_[static_cast<std::size_t>(a)]] - residual[a]) / step;
      }
    }
    const Eigen::FullPivLU<Eigen::MatrixXd> lu(jacobian);
    if (!lu.isInvertible()) break;  // tangent flow: keep the last values
    shifted = lu.solve(residual);
    if (!shifted.allFinite()) break;
    for (int a = 0; a < p; ++a) mode_[sliding_[static_cast<std::size_t>(a)]] -= shifted[a];
  }
}

bool SwitchingModes::CacheHit(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                              const Eigen::Ref<const Eigen::VectorXd>& u) const {
  // The same point (SamePoint) with no event since.
  return cache_valid_ && cache_events_ == events_ && SamePoint(t, x, u, cache_t_, cache_x_, cache_u_);
}

void SwitchingModes::SetDirections() {
  // Unique over all instances, so that a cache keyed on it never matches another object that
  // happens to live at the same address.
  static std::atomic<long> counter{0};
  cache_valid_ = false;
  generation_ = ++counter;
  sliding_.clear();
  for (int i = 0; i < q_; ++i) {
    const int s = state_[static_cast<std::size_t>(i)];
    if (s == 0) {
      sliding_.push_back(i);
      directions_[static_cast<std::size_t>(2 * i)] = -1;
      directions_[static_cast<std::size_t>(2 * i + 1)] = -1;
    } else {
      mode_[i] = s;
      directions_[static_cast<std::size_t>(2 * i)] = -s;
      directions_[static_cast<std::size_t>(2 * i + 1)] = -1;  // the constant 1 never crosses
    }
  }
}

void SwitchingModes::Reset(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                           const Eigen::Ref<const Eigen::VectorXd>& u) {
  last_u_ = u;
  system_.Switches(t, x, u, g_);
  for (int i = 0; i < q_; ++i) {
    state_[static_cast<std::size_t>(i)] = g_[i] > 0.0 ? 1 : -1;
    mode_[i] = state_[static_cast<std::size_t>(i)];
  }
  SetDirections();
  for (int i = 0; i < q_; ++i) {
    if (g_[i] != 0.0) continue;
    const int s = Decide(i, 0, t, x, u);
    state_[static_cast<std::size_t>(i)] = s;
    mode_[i] = s == 0 ? 0.0 : s;
    SetDirections();
  }
  SolveSliding(t, x, u);
}

void SwitchingModes::Update(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                            const Eigen::Ref<const Eigen::VectorXd>& u) {
  // The same control as before: the flow is continuous here and the events were tracked, so the
  // modes stand.
  if (last_u_.size() == u.size() && (last_u_.array() == u.array()).all()) return;
  last_u_ = u;
  system_.Switches(t, x, u, g_);
  bool changed = false;
  for (int i = 0; i < q_; ++i) {
    const int s = state_[static_cast<std::size_t>(i)];
    // Sliding surfaces are left below when the new s* is outside [−1, 1]; a side is decided
    // again only on the surface itself.
    if (s == 0 || g_[i] != 0.0) continue;
    const int decided = Decide(i, s, t, x, u);
    if (decided != s) {
      state_[static_cast<std::size_t>(i)] = decided;
      if (decided != 0) mode_[i] = decided;
      changed = true;
    }
  }
  if (changed) {
    SetDirections();
    ++events_;
  }
  SolveSliding(t, x, u);
  // A sliding value the new control put outside [−1, 1]: the surface is left to that side.
  bool left = false;
  for (int i : std::vector<int>(sliding_)) {
    if (std::abs(mode_[i]) > 1.0) {
      state_[static_cast<std::size_t>(i)] = mode_[i] > 0.0 ? 1 : -1;
      left = true;
    }
  }
  if (left) {
    SetDirections();
    SolveSliding(t, x, u);
    ++events_;
  }
}

void SwitchingModes::OnEvent(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                             const Eigen::Ref<const Eigen::VectorXd>& u, const int* fired) {
  last_event_.clear();
  for (int i = 0; i < q_; ++i) {
    const bool first = fired[2 * i] != 0;
    const bool second = fired[2 * i + 1] != 0;
    if (!first && !second) continue;
    const int s = state_[static_cast<std::size_t>(i)];
    int next = s;
    if (s != 0) {
      next = Decide(i, s, t, x, u);  // g_i reached 0 from side s
    } else {
      next = first ? 1 : -1;  // s* reached +1 (1 − s* = 0) or −1 (1 + s* = 0)
    }
    state_[static_cast<std::size_t>(i)] = next;
    if (next != 0) mode_[i] = next;
    SetDirections();
    last_event_.push_back({i, next, t});
  }
  SolveSliding(t, x, u);
  ++events_;
}

std::string SwitchingModes::last_event() const {
  std::ostringstream log;
  log << std::setprecision(10);
  for (const Switch& s : last_event_) {
    log << (log.tellp() > 0 ? "; " : "") << "switch " << s.surface
        << (s.next == 0 ? " sliding" : s.next > 0 ? " to side +1" : " to side -1")
        << " at t = " << s.t;
  }
  return log.str();
}

bool SwitchingModes::ProjectOntoSurfaces(double t, Eigen::Ref<Eigen::VectorXd> x,
                                         const Eigen::Ref<const Eigen::VectorXd>& u) {
  bool changed = false;
  for (int i : sliding_) {
    system_.Switches(t, x, u, g_);
    if (g_[i] == 0.0) continue;
    system_.SwitchJacobian(t, x, u, dg_);
    const double norm = dg_.row(i).squaredNorm();
    if (!(norm > 0.0)) continue;
    x -= (g_[i] / norm) * dg_.row(i).transpose();
    changed = true;
  }
  if (changed) cache_valid_ = false;
  return changed;
}

void SwitchingModes::Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                         const Eigen::Ref<const Eigen::VectorXd>& u,
                         Eigen::Ref<Eigen::VectorXd> dxdt) {
  SolveSliding(t, x, u);
  if (f_current_) {
    dxdt = f_;
    return;
  }
  system_.RhsInMode(t, x, u, mode_, dxdt);
  ++evaluations_;
}

void SwitchingModes::Jacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                              const Eigen::Ref<const Eigen::VectorXd>& u,
                              Eigen::Ref<Eigen::MatrixXd> jacobian) {
  system_.JacobianInMode(t, x, u, mode_, jacobian);
}

void SwitchingModes::EventFunctions(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                                    const Eigen::Ref<const Eigen::VectorXd>& u, double* r) {
  system_.Switches(t, x, u, g_);
  if (!sliding_.empty()) SolveSliding(t, x, u);
  for (int i = 0; i < q_; ++i) {
    if (state_[static_cast<std::size_t>(i)] != 0) {
      r[2 * i] = g_[i];
      r[2 * i + 1] = 1.0;
    } else {
      r[2 * i] = 1.0 - mode_[i];
      r[2 * i + 1] = 1.0 + mode_[i];
    }
  }
}

bool SwitchingModes::Crossed(int j, double before, double after) const {
  const int direction = directions_[static_cast<std::size_t>(j)];
  return direction < 0 ? (before > 0.0 && after <= 0.0) : (before < 0.0 && after >= 0.0);
}

namespace {

// One RK4 step of length h in the current modes; false at a non-finite stage.
bool PlainStep(SwitchingModes& modes, double t, double h, Eigen::VectorXd& x,
               const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::VectorXd& work) {
  const int n = static_cast<int>(x.size());
  const auto rhs = [&](Rk4Stage stage, const double* state, double* dxdt) {
    const double ts = stage == Rk4Stage::kStart ? t : stage == Rk4Stage::kMiddle ? t + 0.5 * h
                                                                                 : t + h;
    Eigen::Map<Eigen::VectorXd> out(dxdt, n);
    modes.Rhs(ts, Eigen::Map<const Eigen::VectorXd>(state, n), u, out);
    return out.allFinite();
  };
  return Rk4Step(n, h, x.data(), work.data(), rhs) == 0;
}

}  // namespace

bool Rk4StepWithEvents(SwitchingModes& modes, double t, double h, Eigen::Ref<Eigen::VectorXd> x,
                       const Eigen::Ref<const Eigen::VectorXd>& u) {
  const int n = static_cast<int>(x.size());
  const int e = modes.num_event_functions();
  thread_local Eigen::VectorXd start, trial, work, r0, r1, rt, r_lo, r_hi;
  thread_local std::vector<int> fired;
  // The event functions at the end of this thread's last step without an event.
  thread_local bool cache_valid = false;
  thread_local const SwitchingModes* cache_owner = nullptr;
  thread_local long cache_generation = -1;
  thread_local int cache_size = -1;
  thread_local double cache_t = 0.0;
  thread_local Eigen::VectorXd cache_x, cache_u, cache_r;
  start.resize(n);
  trial.resize(n);
  work.resize(5 * n);
  r0.resize(e);
  r1.resize(e);
  rt.resize(e);
  double remaining = h;
  for (long events = 0; events <= SwitchingModes::kMaxEventsPerInterval; ++events) {
    start = x;
    trial = start;
    if (!PlainStep(modes, t, remaining, trial, u, work)) return false;
    if (e == 0) {
      x = trial;
      return true;
    }
    // The event functions at the start are those at the end of the previous step when nothing
    // changed since (same point, same modes): one evaluation per step instead of two.
    if (!(cache_valid && cache_owner == &modes && cache_generation == modes.generation() &&
          cache_size == e && modes.SamePoint(t, start, u, cache_t, cache_x, cache_u))) {
      modes.EventFunctions(t, start, u, r0.data());
    } else {
      r0 = cache_r;
    }
    modes.EventFunctions(t + remaining, trial, u, r1.data());
    bool any = false;
    for (int j = 0; j < e; ++j) any = any || modes.Crossed(j, r0[j], r1[j]);
    if (!any) {
      x = trial;
      cache_valid = true;
      cache_owner = &modes;
      cache_generation = modes.generation();
      cache_size = e;
      cache_x = trial;
      cache_u = u;
      cache_t = t + remaining;
      cache_r = r1;
      return true;
    }
    // Illinois method on the step fraction θ ∈ (0, 1] for the earliest crossing: the bracket
    // [lo, hi] holds a crossing of at least one function; each trial is a step of θ·remaining.
    double lo = 0.0, hi = 1.0;
    r_lo = r0;
    r_hi = r1;
    bool bisect = false;
    for (int iteration = 0; iteration < 200 && (hi - lo) > 1e-12; ++iteration) {
      // The earliest zero of the crossing functions by linear interpolation (regula falsi); a
      // bisection after any interpolation that did not halve the bracket, so that it shrinks at
      // least geometrically.
      double theta = hi;
      for (int j = 0; j < e; ++j) {
        if (!modes.Crossed(j, r_lo[j], r_hi[j])) continue;
        const double denominator = r_lo[j] - r_hi[j];
        const double guess = denominator != 0.0 ? lo + (hi - lo) * r_lo[j] / denominator : hi;
        theta = std::min(theta, guess);
      }
      if (bisect) theta = 0.5 * (lo + hi);
      theta = std::clamp(theta, lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo));
      const double width = hi - lo;
      trial = start;
      if (!PlainStep(modes, t, theta * remaining, trial, u, work)) return false;
      modes.EventFunctions(t + theta * remaining, trial, u, rt.data());
      bool crossed = false;
      for (int j = 0; j < e; ++j) crossed = crossed || modes.Crossed(j, r_lo[j], rt[j]);
      if (crossed) {
        hi = theta;
        r_hi = rt;
      } else {
        lo = theta;
        r_lo = rt;
      }
      bisect = !bisect && (hi - lo) > 0.5 * width;
    }
    // Advance to the crossing (the end of the bracket, where the function has crossed).
    trial = start;
    if (!PlainStep(modes, t, hi * remaining, trial, u, work)) return false;
    fired.assign(static_cast<std::size_t>(e), 0);
    for (int j = 0; j < e; ++j) fired[static_cast<std::size_t>(j)] = modes.Crossed(j, r_lo[j], r_hi[j]);
    x = trial;
    const double advanced = hi * remaining;
    t += advanced;
    remaining -= advanced;
    modes.OnEvent(t, x, u, fired.data());
    modes.ProjectOntoSurfaces(t, x, u);
    if (remaining <= 1e-12 * h) return true;
  }
  return false;
}

}  // namespace integrators
