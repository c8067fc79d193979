"""Bad input raises ValueError, an impossible computation RuntimeError, with the library's own
message (the one the command-line tool prints for the same mistake)."""

import numpy as np
import pytest

import sindy
from conftest import run, write_csv

RNG = np.random.default_rng(0)
X = RNG.normal(size=(50, 2))


def test_non_finite_values_name_the_row_and_column():
    x = X.copy()
    x[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"x: row 3, column 1 is nan; every value must be finite"):
        sindy.fit(x, t=0.1)
    with pytest.raises(ValueError, match=r"x \(episode 1\): row 0, column 0 is inf"):
        sindy.fit([X, np.full((5, 2), np.inf)], t=0.1)


@pytest.mark.parametrize("kwargs, message", [
    (dict(t=np.arange(49) * 0.1), r"t: has 49 times, but x has 50 samples"),
    (dict(t=0.1, u=np.zeros((49, 1))), r"u: has 49 rows, but x has 50 samples"),
    (dict(t=np.r_[0.0, 0.0, np.arange(2, 50) * 0.1]), r"t: t\[1\] = 0 is not after t\[0\]"),
    (dict(t=-1.0), r"a sampling interval must be finite and > 0"),
    (dict(), r"t is required"),
    (dict(t=0.1, feature_names=["a", "a"]), r"'a' names two signals"),
    (dict(t=0.1, feature_names=["a", "b", "c"]), r"feature_names: 3 names for 2 state columns"),
    (dict(t=0.1, feature_names=["1a", "b"]), r"feature_names '1a': not a valid variable name"),
    (dict(t=0.1, method="lasso"), r"--method 'lasso': expected stlsq or best-subset"),
    (dict(t=0.1, derivative="fd3"), r"--derivative 'fd3': expected auto, fd, fd2, fd4"),
    (dict(t=0.1, criterion="aic"), r"criterion 'aic': expected bic or aicc"),
    (dict(t=0.1, terms=["sin("]), r"terms: cannot parse term 'sin\('"),
    (dict(t=0.1, threshold=-1.0), r"threshold"),
    (dict(t=0.1, ensemble=3, method="best-subset"), r"cannot be combined"),
])
def test_bad_arguments_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sindy.fit(X, **kwargs)


def test_shapes():
    with pytest.raises(ValueError, match=r"a 1-D or 2-D array \(samples x signals\), got 3-D"):
        sindy.fit(np.zeros((4, 2, 2)), t=0.1)
    model = sindy.Model(terms=["x"], coefficients=[[-2.0]], state_names=["x"])
    with pytest.raises(ValueError, match=r"x: has 2 column\(s\); expected 1"):
        model.predict(np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"x0: has 2 entries; expected 1"):
        model.simulate([1.0, 2.0], [0.0, 1.0])
    with pytest.raises(ValueError, match=r"coefficients: has 2 column\(s\); expected 1"):
        sindy.Model(terms=["x"], coefficients=[[1.0, 2.0]], state_names=["x"])
    with pytest.raises(ValueError, match=r"u: required"):
        sindy.Model(terms=["u"], coefficients=[[1.0]], state_names=["x"],
                    control_names=["u"]).predict(np.zeros((2, 1)))


def test_impossible_fits_are_runtime_errors():
    collinear = np.column_stack([X[:, 0], 2 * X[:, 0]])
    with pytest.raises(RuntimeError, match=r"rank-deficient on x .*'x0' and 'x1' are collinear"):
        sindy.fit(collinear, t=0.1, library="poly:1")
    with pytest.raises(RuntimeError, match=r"x: episode 0 has 2 samples; fd2 needs at least 3"):
        sindy.fit(X[:2], t=0.1)


def test_files_and_envs():
    with pytest.raises(RuntimeError, match=r"/nonexistent/model.json: cannot open the file"):
        sindy.load("/nonexistent/model.json")
    with pytest.raises(RuntimeError, match=r"not a JSON model file"):
        sindy.Model.from_json("{")
    with pytest.raises(ValueError, match=r"unknown env 'Nope'; the envs are CartPole-v1"):
        sindy.make("Nope")
    with pytest.raises(ValueError, match=r"unknown effect 'friction'; the effects are viscous"):
        sindy.make("pendulum", effects={"friction": 1.0})
    env = sindy.make("pendulum")
    with pytest.raises(RuntimeError, match=r"Pendulum-v1: Step before the first Reset"):
        env.step([0.0])
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"action: entry 0 is nan"):
        env.step([np.nan])
    cartpole = sindy.make("cartpole")
    cartpole.reset(seed=0)
    with pytest.raises(ValueError, match=r"CartPole-v1: action 2 is not one of 0..1"):
        cartpole.step(2)


def test_the_messages_are_those_of_the_tool(tmp_path, cli):
    # The same mistakes through `sindy fit`: exit 2 and the same text on stderr.
    write_csv(tmp_path / "d.csv", ["t", "a", "b"], [np.arange(50) * 0.1, X])
    for option, kwargs in ((["--library", "poly:x"], dict(library="poly:x")),
                           (["--derivative", "savgol:8:3"], dict(derivative="savgol:8:3"))):
        with pytest.raises(ValueError) as caught:
            sindy.fit(X, t=0.1, feature_names=["a", "b"], **kwargs)
        result = run(cli, "fit", tmp_path / "d.csv", "--state", "a,b", *option)
        assert result.returncode == 2
        assert str(caught.value) in result.stderr, (str(caught.value), result.stderr)
    with pytest.raises(RuntimeError) as caught:
        sindy.fit(np.column_stack([X[:, 0], 2 * X[:, 0]]), t=0.1, library="poly:1",
                  feature_names=["a", "b"])
    write_csv(tmp_path / "c.csv", ["t", "a", "b"], [np.arange(50) * 0.1, X[:, 0], 2 * X[:, 0]])
    result = run(cli, "fit", tmp_path / "c.csv", "--state", "a,b", "--library", "poly:1")
    assert result.returncode == 2
    # The source differs (the CSV's path there, "x" here); the rest of the message is the same.
    tail = str(caught.value).split(" on x ", 1)[1]
    assert tail.split(": ", 1)[1] in result.stderr
