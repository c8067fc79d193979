#include "envs/effects.hpp"

#include <charconv>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace envs {

const char* ToString(Effect effect) {
  switch (effect) {
    case Effect::kViscous:
      return "viscous";
    case Effect::kCoulomb:
      return "coulomb";
    case Effect::kDrag:
      return "drag";
    case Effect::kDeadzone:
      return "deadzone";
    case Effect::kSaturation:
      return "saturation";
    case Effect::kBias:
      return "bias";
  }
  return "?";
}

std::ostream& operator<<(std::ostream& os, Effect effect) { return os << ToString(effect); }

const char* Describe(Effect effect) {
  switch (effect) {
    case Effect::kViscous:
      return "viscous damping: adds -viscous*v";
    case Effect::kCoulomb:
      return "Coulomb (dry) friction: adds -coulomb*sign(v)";
    case Effect::kDrag:
      return "quadratic (air) drag: adds -drag*v*|v|";
    case Effect::kDeadzone:
      return "actuator dead band: u -> sign(u)*max(|u| - deadzone, 0)";
    case Effect::kSaturation:
      return "actuator saturation: |u| limited to u_max - saturation";
    case Effect::kBias:
      return "constant bias force or torque: adds +bias";
  }
  return "?";
}

double Effects::Get(Effect effect) const {
  switch (effect) {
    case Effect::kViscous:
      return viscous;
    case Effect::kCoulomb:
      return coulomb;
    case Effect::kDrag:
      return drag;
    case Effect::kDeadzone:
      return deadzone;
    case Effect::kSaturation:
      return saturation;
    case Effect::kBias:
      return bias;
  }
  return 0.0;
}

void Effects::Set(Effect effect, double value) {
  switch (effect) {
    case Effect::kViscous:
      viscous = value;
      return;
    case Effect::kCoulomb:
      coulomb = value;
      return;
    case Effect::kDrag:
      drag = value;
      return;
    case Effect::kDeadzone:
      deadzone = value;
      return;
    case Effect::kSaturation:
      saturation = value;
      return;
    case Effect::kBias:
      bias = value;
      return;
  }
}

bool Effects::any() const {
  for (const Effect effect : kAllEffects) {
    if (Get(effect) != 0.0) return true;
  }
  return false;
}

std::vector<Effect> Effects::active() const {
  std::vector<Effect> result;
  for (const Effect effect : kAllEffects) {
    if (Get(effect) != 0.0) result.push_back(effect);
  }
  return result;
}

void Effects::Validate() const {
  for (const Effect effect : kAllEffects) {
    const double value = Get(effect);
    const bool signed_effect = effect == Effect::kBias;
    if (!std::isfinite(value) || (!signed_effect && value < 0.0)) {
      std::ostringstream message;
      message << "Effects::" << ToString(effect) << " = " << value << "; must be finite"
              << (signed_effect ? "" : " and >= 0");
      throw std::invalid_argument(message.str());
    }
  }
}

namespace {

std::string EffectList() {
  std::string list;
  for (const Effect effect : kAllEffects) {
    if (!list.empty()) list += ", ";
    list += ToString(effect);
  }
  return list;
}

}  // namespace

Effect ParseEffectName(std::string_view name) {
  for (const Effect effect : kAllEffects) {
    if (name == ToString(effect)) return effect;
  }
  std::ostringstream message;
  message << "unknown effect '" << name << "'; the effects are " << EffectList();
  throw std::invalid_argument(message.str());
}

void ParseEffectAssignment(std::string_view text, Effects& effects) {
  const std::size_t equals = text.find('=');
  if (equals == std::string_view::npos) {
    std::ostringstream message;
    message << "effect '" << text << "': expected NAME=VALUE, e.g. viscous=0.1 (the effects are "
            << EffectList() << ")";
    throw std::invalid_argument(message.str());
  }
  const Effect effect = ParseEffectName(text.substr(0, equals));
  const std::string_view number = text.substr(equals + 1);
  double value = 0.0;
  const char* end = number.data() + number.size();
  const auto [ptr, error] = std::from_chars(number.data(), end, value);
  if (number.empty() || error != std::errc() || ptr != end || !std::isfinite(value)) {
    std::ostringstream message;
    message << "effect '" << text << "': cannot parse '" << number << "' as a finite number";
    throw std::invalid_argument(message.str());
  }
  effects.Set(effect, value);
}

}  // namespace envs
