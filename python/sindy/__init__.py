"""sindy: sparse identification of nonlinear dynamics (SINDy with control) and model-based RL.

The Python face of the C++ libraries of this repository: the same fits, model files,
comparisons, diagnosis, validation, environments and training as the ``sindy`` command line.

    import numpy as np, sindy
    model = sindy.fit(x, t=0.002, library="poly:2", threshold=0.1, feature_names=["x", "y", "z"])
    model.print()
    x_sim = model.simulate(x[0], t)
"""

import os as _os

from . import _core
from ._core import __version__
from ._envs import (Box, Discrete, Env, EnvSpec, ModelEnv, envs, make, make_model_env, record,
                    true_model)
from ._model import (FitWarning, Model, SimulationError, diagnose, estimate_noise, fit,
                     load, stick_slip_data)
from ._train import TrainResult, aggregate_sweep, train, validate

# An installed package carries the MJCF model of InvertedPendulum-v4 in sindy/models: point the
# envs library at it unless the user chose a folder (in the build tree the library finds the
# source tree's copy itself).
_models = _os.path.join(_os.path.dirname(__file__), "models")
if "SINDY_MODEL_DIR" not in _os.environ and _os.path.isdir(_models):
    _os.environ["SINDY_MODEL_DIR"] = _models

__all__ = ["Box", "Discrete", "Env", "EnvSpec", "FitWarning", "Model", "ModelEnv",
           "SimulationError", "TrainResult", "aggregate_sweep", "diagnose", "envs", "estimate_noise",
           "fit", "load", "make",
           "make_model_env", "record", "stick_slip_data", "train", "true_model", "validate",
           "__version__"]
