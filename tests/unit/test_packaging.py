"""Packaging that installs what a command needs (issue 26, item 5): the optional
dependencies are extras of pyproject.toml, and a command (or function) that needs a missing
extra names the one to install; the metadata is what the packaging standards expect.

A missing extra is made by hiding its module (``sys.modules[name] = None`` makes ``import
name`` fail, as it does where the package is not installed)."""
import contextlib
import io
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DASK = 'pip install "mr-suspension-cosim[dask]"'


def _pyproject() -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _cli(*args):
    """``mr-cosim ARGS`` in this process: (exit code, stderr)."""
    from cosim.cli.main import main
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in args])
    return code, err.getvalue()


@pytest.fixture
def no_dask(monkeypatch):
    for name in ("dask", "distributed"):
        monkeypatch.setitem(sys.modules, name, None)


@pytest.mark.parametrize("args, who", [
    (("sweep", "--alpha", "0.2,0.6", "--out", "{out}"), "mr-cosim sweep"),
    (("sweep", "--throughput", "2"), "mr-cosim sweep --throughput"),
    (("inverse", "{out}.toml", "--out", "{out}"), "mr-cosim inverse"),
    (("bench", "--no-other-masters"), "mr-cosim bench's sweep throughput"),
], ids=["sweep", "sweep-throughput", "inverse", "bench"])
def test_a_command_that_needs_dask_names_the_extra(no_dask, tmp_path, args, who):
    out = tmp_path / "out"
    code, err = _cli(*(a.format(out=out) for a in args))
    assert code == 2, err
    assert f"{who}" in err and "needs distributed, which is not installed" in err, err
    assert DASK in err, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert not out.exists()  # refused before any work: no output folder


def test_the_python_api_names_the_extra_too(no_dask):
    from cosim.errors import MissingExtra, UsageError
    from cosim.runs.cluster import open_client
    with pytest.raises(MissingExtra, match=r'a Dask cluster .* pip install '
                                           r'"mr-suspension-cosim\[dask\]"') as caught:
        with open_client(1):
            pass
    # a UsageError (exit 2 on the command line) and an ImportError, for code catching that
    assert isinstance(caught.value, UsageError) and isinstance(caught.value, ImportError)


def test_a_broken_dependency_of_an_extra_is_named(monkeypatch, tmp_path):
    # the extra's module installed but one of its own imports missing: the extra is still
    # named, and so is the module that is missing
    from cosim.errors import MissingExtra, import_extra
    (tmp_path / "mrsc_fake_extra.py").write_text("import distributed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.delitem(sys.modules, "mrsc_fake_extra", raising=False)
    with pytest.raises(MissingExtra, match=r"^f\(\) needs mrsc_fake_extra, which is not "
                                           r"installed \(its dependency distributed is "
                                           r'missing\): pip install "mr-suspension-cosim'
                                           r'\[dask\]"$'):
        import_extra("mrsc_fake_extra", "dask", "f()")


def test_the_extras_are_the_ones_the_messages_name():
    project = _pyproject()["project"]
    extras = project["optional-dependencies"]
    assert not [d for d in project["dependencies"] if d.startswith(("dask", "distributed"))]
    assert any(d.startswith("dask[distributed]") for d in extras["dask"])
    assert any(d.startswith("pandas") for d in extras["pandas"])
    # fmpy.util.plot_result draws with plotly; its PNG export needs kaleido
    assert {d.split(">")[0] for d in extras["plotly"]} == {"plotly", "kaleido"}
    # the README's test command installs everything the suite needs: the sweeps' dask too
    assert "mr-suspension-cosim[dask]" in extras["test"]


def test_the_metadata_is_the_standard_one():
    project = _pyproject()["project"]
    # PEP 639: an SPDX expression and the license files, which setuptools reads from 77 on
    assert isinstance(project["license"], str) and "MIT" in project["license"]
    assert all((ROOT / f).is_file() for f in project["license-files"])
    requires = _pyproject()["build-system"]["requires"]
    floor = [r for r in requires if r.startswith("setuptools>=")]
    assert floor and int(floor[0].split(">=")[1].split(".")[0]) >= 77, requires
    assert project["authors"] and all(a.get("name") for a in project["authors"])
    assert not any(c.startswith("License ::") for c in project["classifiers"])  # PEP 639


def test_version_is_the_distributions():
    import cosim
    from importlib.metadata import PackageNotFoundError, version
    try:
        installed = version("mr-suspension-cosim")
    except PackageNotFoundError:
        pytest.skip("mr-suspension-cosim is not installed (pip install -e . installs it)")
    assert cosim.__version__ == installed == _pyproject()["project"]["version"]
    from cosim.cli.main import make_parser
    with pytest.raises(SystemExit), contextlib.redirect_stdout(io.StringIO()) as out:
        make_parser().parse_args(["--version"])
    assert out.getvalue().strip() == f"mr-cosim {installed}"
