#pragma once
// Every public header of the integrators library, for programs that want all of it:
//   #include <integrators/integrators.hpp>
#include "integrators/adaptive.hpp"
#include "integrators/arkode.hpp"
#include "integrators/cvode.hpp"
#include "integrators/ode.hpp"
#include "integrators/rk4.hpp"
