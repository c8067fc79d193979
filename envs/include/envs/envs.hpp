#pragma once
// Every public header of the envs library, for programs that want all of it:
//   #include <envs/envs.hpp>
#include "envs/cartpole.hpp"
#include "envs/effects.hpp"
#include "envs/env.hpp"
#include "envs/inverted_pendulum.hpp"
#include "envs/mountain_car.hpp"
#include "envs/pendulum.hpp"
#include "envs/policies.hpp"
#include "envs/protocol.hpp"
#include "envs/recording.hpp"
