#pragma once
// Helpers shared by the env sources (not part of the public API).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>

#include "envs/effects.hpp"
#include "envs/env.hpp"

namespace envs::internal {

/// A dynamic vector from values (built element by element: copying a fixed-size temporary
/// triggers a false -Warray-bounds in GCC 12 with AVX-512).
inline Eigen::VectorXd Vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (const double value : values) v[i++] = value;
  return v;
}

/// sign(v) with sign(0) = 0.
inline double Sign(double v) { return static_cast<double>((v > 0.0) - (v < 0.0)); }

/// numpy's clip for finite bounds: min(max(x, low), high).
inline double Clip(double x, double low, double high) { return std::min(std::max(x, low), high); }

/// The actuator part of the hidden effects: the dead band, then the lowered limit.
inline double ShapeControl(const Effects& effects, double control, double control_limit) {
  double shaped = control;
  if (effects.deadzone > 0.0) {
    shaped = std::copysign(std::max(std::abs(shaped) - effects.deadzone, 0.0), shaped);
  }
  if (effects.saturation > 0.0) {
    const double limit = control_limit - effects.saturation;
    shaped = Clip(shaped, -limit, limit);
  }
  return shaped;
}

/// The force part of the hidden effects at velocity v: damping, friction, drag and bias.
inline double EffectForce(const Effects& effects, double v) {
  return -effects.viscous * v - effects.coulomb * Sign(v) - effects.drag * v * std::abs(v) +
         effects.bias;
}

/// The control the dynamics sees with effects switched on (see effects.hpp).
inline double EffectiveControl(const Effects& effects, double control, double control_limit,
                               double v) {
  return ShapeControl(effects, control, control_limit) + EffectForce(effects, v);
}

/// U[low, high) as numpy draws it: low + (high - low) * U[0, 1), with U[0, 1) from the top 53
/// bits of one 64-bit draw.
inline double Uniform(std::mt19937_64& rng, double low, double high) {
  const double unit = static_cast<double>(rng() >> 11) * 0x1.0p-53;
  return low + (high - low) * unit;
}

/// The process-wide task instances.
const Task& CartPoleTaskInstance();
const Task& PendulumTaskInstance();
const Task& MountainCarTaskInstance();
const Task& InvertedPendulumTaskInstance();

}  // namespace envs::internal
