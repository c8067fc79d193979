#pragma once
// Every public header of the validation library, for programs that want all of it:
//   #include <validation/validation.hpp>
#include "validation/accuracy.hpp"
#include "validation/compare.hpp"
#include "validation/diagnose.hpp"
#include "validation/effects.hpp"
#include "validation/gate.hpp"
#include "validation/prediction.hpp"
#include "validation/residuals.hpp"
#include "validation/simulation.hpp"
