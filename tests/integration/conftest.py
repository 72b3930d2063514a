"""Fixtures of the integration tests: FMUs written as a third party writes them
(foreign_fmus.py), built once per session."""
import pytest

from foreign_fmus import NoCompiler, build_python_foreign, build_typed_echo


@pytest.fixture(scope="session")
def typed_echo_fmu(tmp_path_factory):
    """TypedEcho.fmu (foreign_fixtures/typed_echo.c), compiled here; skipped without a C
    compiler."""
    try:
        return build_typed_echo(tmp_path_factory.mktemp("typed_echo"))
    except NoCompiler as e:
        pytest.skip(str(e))


@pytest.fixture(scope="session")
def python_foreign_fmus(tmp_path_factory):
    """``{"TypedSource": path, "TypedSink": path}``: plain pythonfmu FMUs."""
    return build_python_foreign(tmp_path_factory.mktemp("python_foreign"))
