#pragma once
// Hidden effects: extra physics that the standard Gymnasium environments do not have, switched on
// with a magnitude each. They make the "data with a hidden effect" that the diagnosis workflow is
// tested on. With every magnitude at zero an env is exactly the standard one.
//
// Every effect is a generalised force in the env's control units (the units of the `control` that
// `Task::ActionToControl` returns: CartPole and InvertedPendulum newtons on the cart, Pendulum
// newton-metres on the joint, MountainCar the dimensionless force of its velocity equation), acting
// where the control acts. With v the velocity of that coordinate (x_dot, theta_dot or velocity)
// and u the nominal control, the dynamics see
//
//   u_shaped = saturate(deadzone(u))
//   deadzone(u) = sign(u) * max(|u| - deadzone, 0)              (continuous dead band)
//   saturate(u) = clamp(u, -(u_max - saturation), u_max - saturation)
//   u_dyn = u_shaped - viscous*v - coulomb*sign(v) - drag*v*|v| + bias      (sign(0) = 0)
//
// in place of u. The reward functions keep the nominal action: the effects are hidden from the
// agent, not part of the task.

#include <array>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace envs {

/// The kinds of hidden effect.
enum class Effect { kViscous, kCoulomb, kDrag, kDeadzone, kSaturation, kBias };

/// Every effect, in the order above.
inline constexpr std::array<Effect, 6> kAllEffects = {Effect::kViscous,    Effect::kCoulomb,
                                                      Effect::kDrag,       Effect::kDeadzone,
                                                      Effect::kSaturation, Effect::kBias};

/// The name used on the command line and in messages: "viscous", "coulomb", "drag", "deadzone",
/// "saturation", "bias".
const char* ToString(Effect effect);
std::ostream& operator<<(std::ostream& os, Effect effect);
/// One line saying what the effect adds, e.g. "viscous damping: -viscous * v".
const char* Describe(Effect effect);

/// The magnitudes of the hidden effects (units: see the top of this header; u for the control
/// unit, v for the velocity unit of the coordinate the control drives). All zero is the standard
/// env.
struct Effects {
  /// Viscous damping b: adds -b*v  [u/(v)], >= 0.
  double viscous = 0.0;
  /// Coulomb (dry) friction mu: adds -mu*sign(v)  [u], >= 0.
  double coulomb = 0.0;
  /// Quadratic (air) drag c: adds -c*v*|v|  [u/(v^2)], >= 0.
  double drag = 0.0;
  /// Actuator dead band d: |u| <= d gives 0, larger |u| loses d  [u], >= 0.
  double deadzone = 0.0;
  /// Actuator saturation s: the actuator's limit drops from u_max to u_max - s  [u],
  /// 0 <= s < u_max (the env checks the upper bound).
  double saturation = 0.0;
  /// Constant bias force or torque beta: adds +beta  [u], any sign.
  double bias = 0.0;

  /// The magnitude of `effect`.
  double Get(Effect effect) const;
  /// Sets the magnitude of `effect` (not validated; see Validate).
  void Set(Effect effect, double value);
  /// True when any magnitude is non-zero.
  bool any() const;
  /// The effects with a non-zero magnitude, in kAllEffects order.
  std::vector<Effect> active() const;
  /// Throws std::invalid_argument naming the first field that is out of range, e.g.
  /// "Effects::viscous = -1; must be finite and >= 0".
  void Validate() const;
};

/// Parses an effect name; throws std::invalid_argument "unknown effect 'foo'; the effects are
/// viscous, coulomb, drag, deadzone, saturation, bias".
Effect ParseEffectName(std::string_view name);

/// Parses "NAME=VALUE" (the `--effect` syntax) and sets that field of `effects`. Throws
/// std::invalid_argument naming the text when the name is unknown, the '=' is missing, or the
/// value is not a finite number.
void ParseEffectAssignment(std::string_view text, Effects& effects);

}  // namespace envs
