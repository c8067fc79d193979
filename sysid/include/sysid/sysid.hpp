#pragma once
// Every public header of the sysid library, for programs that want all of it:
//   #include <sysid/sysid.hpp>
#include "sysid/csv.hpp"
#include "sysid/derivative.hpp"
#include "sysid/ensemble.hpp"
#include "sysid/expression.hpp"
#include "sysid/files.hpp"
#include "sysid/fit.hpp"
#include "sysid/library.hpp"
#include "sysid/metrics.hpp"
#include "sysid/model.hpp"
#include "sysid/pipeline.hpp"
#include "sysid/provenance.hpp"
#include "sysid/refine.hpp"
#include "sysid/selection.hpp"
#include "sysid/stlsq.hpp"
#include "sysid/trajectory.hpp"
