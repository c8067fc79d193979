// Effects: names, parsing of NAME=VALUE, validation, and the checks an env applies.

#include "envs/effects.hpp"

#include <boost/test/unit_test.hpp>
#include <sstream>

#include "envs/env.hpp"
#include "test_util.hpp"

using test_util::MessageContains;

BOOST_AUTO_TEST_SUITE(effects)

BOOST_AUTO_TEST_CASE(names_round_trip) {
  for (const envs::Effect effect : envs::kAllEffects) {
    BOOST_TEST(envs::ParseEffectName(envs::ToString(effect)) == effect);
  }
  std::ostringstream text;
  text << envs::Effect::kDrag;
  BOOST_TEST(text.str() == "drag");
}

BOOST_AUTO_TEST_CASE(defaults_are_all_off) {
  const envs::Effects effects;
  BOOST_TEST(!effects.any());
  BOOST_TEST(effects.active().empty());
  for (const envs::Effect effect : envs::kAllEffects) BOOST_TEST(effects.Get(effect) == 0.0);
}

BOOST_AUTO_TEST_CASE(parses_assignments) {
  envs::Effects effects;
  envs::ParseEffectAssignment("viscous=0.25", effects);
  envs::ParseEffectAssignment("bias=-1e-2", effects);
  BOOST_TEST(effects.viscous == 0.25);
  BOOST_TEST(effects.bias == -0.01);
  BOOST_TEST(effects.active().size() == 2u);
  BOOST_TEST(effects.any());
}

BOOST_AUTO_TEST_CASE(rejects_unknown_names_and_lists_the_valid_ones) {
  envs::Effects effects;
  BOOST_CHECK_EXCEPTION(envs::ParseEffectAssignment("friction=1", effects), std::invalid_argument,
                        MessageContains("unknown effect 'friction'; the effects are viscous, "
                                        "coulomb, drag, deadzone, saturation, bias"));
}

BOOST_AUTO_TEST_CASE(rejects_malformed_assignments) {
  envs::Effects effects;
  BOOST_CHECK_EXCEPTION(envs::ParseEffectAssignment("viscous", effects), std::invalid_argument,
                        MessageContains("expected NAME=VALUE"));
  BOOST_CHECK_EXCEPTION(envs::ParseEffectAssignment("viscous=abc", effects), std::invalid_argument,
                        MessageContains("cannot parse 'abc'"));
  BOOST_CHECK_EXCEPTION(envs::ParseEffectAssignment("viscous=", effects), std::invalid_argument,
                        MessageContains("as a finite number"));
  BOOST_CHECK_EXCEPTION(envs::ParseEffectAssignment("drag=inf", effects), std::invalid_argument,
                        MessageContains("'inf'"));
}

BOOST_AUTO_TEST_CASE(validate_names_the_field_out_of_range) {
  BOOST_CHECK_EXCEPTION(envs::Effects{.viscous = -1.0}.Validate(), std::invalid_argument,
                        MessageContains("Effects::viscous = -1; must be finite and >= 0"));
  BOOST_CHECK_NO_THROW(envs::Effects{.bias = -3.0}.Validate());  // a bias may be negative
}

BOOST_AUTO_TEST_CASE(envs_reject_bad_effects_on_construction) {
  BOOST_CHECK_EXCEPTION(envs::MakeEnv("pendulum", {.saturation = 2.5}), std::invalid_argument,
                        MessageContains("must be < 2 N*m, the actuator limit of Pendulum-v1"));
  BOOST_CHECK_EXCEPTION(envs::MakeEnv("mountaincar", {.coulomb = -0.1}), std::invalid_argument,
                        MessageContains("Effects::coulomb"));
  BOOST_CHECK_EXCEPTION(envs::MakeEnv("cartpole", {.deadzone = 0.5}), std::invalid_argument,
                        MessageContains("CartPole-v1 does not support the effect 'deadzone'"));
}

BOOST_AUTO_TEST_CASE(every_env_lists_its_effects) {
  for (const std::string& id : envs::EnvIds()) {
    const envs::EnvSpec& spec = envs::GetTask(id).spec();
    BOOST_TEST(spec.Supports(envs::Effect::kViscous));
    BOOST_TEST(spec.Supports(envs::Effect::kBias));
    BOOST_TEST(!spec.effects_act_on.empty());
  }
}

BOOST_AUTO_TEST_SUITE_END()
