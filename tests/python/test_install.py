"""`cmake --install` puts a package that imports from the prefix on its own."""

import os
import pathlib
import subprocess
import sys

import pytest


def test_the_installed_package_imports_and_finds_its_models(tmp_path):
    build = os.environ.get("SINDY_BUILD_DIR")
    relative = os.environ.get("SINDY_PYTHON_INSTALL_DIR")
    if not build or not relative:
        pytest.skip("run by CTest, which names the build directory")
    prefix = tmp_path / "prefix"
    subprocess.run([os.environ.get("SINDY_CMAKE", "cmake"), "--install", build, "--component",
                    "python", "--prefix", str(prefix)], check=True, capture_output=True)
    package = prefix / relative / "sindy"
    assert (package / "__init__.py").is_file()
    assert list(package.glob("_core*.so"))
    assert (package / "models" / "inverted_pendulum.xml").is_file()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SINDY_MODEL_DIR")}
    env["PYTHONPATH"] = str(prefix / relative)
    code = ("import os, sindy; env = sindy.make('InvertedPendulum-v4'); obs, _ = env.reset(seed=0);"
            "print(sindy.__file__); print(os.environ['SINDY_MODEL_DIR']); print(obs.shape)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    file, models, shape = result.stdout.splitlines()
    assert pathlib.Path(file).parent == package
    assert pathlib.Path(models) == package / "models"
    assert shape == "(4,)"
