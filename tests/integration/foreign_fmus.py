"""FMUs written as a third party writes them, built for the tests.

- ``TypedEcho`` (``foreign_fixtures/typed_echo.c`` and ``TypedEcho.xml``): an FMI 2.0
  co-simulation FMU in C with its own implementation of every fmi2 function, which includes
  nothing but the three standard FMI 2.0 headers; Real (with units), Integer, Boolean, String
  and Enumeration inputs and outputs, FMU state get/set/serialise, and self-termination at
  its parameter ``stop_time``. Its variables and their closed-form semantics are listed at the
  top of ``typed_echo.c``.
- ``TypedSource`` and ``TypedSink`` (``foreign_fixtures/typed_source_fmu.py``,
  ``typed_sink_fmu.py``): plain pythonfmu FMUs, built with ``pythonfmu build`` and nothing
  else (no units, no InitialUnknowns: what every pythonfmu user gets).

``build_typed_echo`` needs a C compiler (``$CC``, else ``cc``, ``gcc`` or ``clang``): without
one it raises ``NoCompiler``, which the fixtures in ``conftest.py`` turn into a skip.
"""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

FIXTURES = Path(__file__).parent / "foreign_fixtures"
ECHO_SOURCE = FIXTURES / "typed_echo.c"
ECHO_XML = FIXTURES / "TypedEcho.xml"
#: stop_time's start value in typed_echo.c unless ECHO_STOP_TIME is defined
ECHO_DEFAULT_STOP_TIME = 1e9
PYTHON_SCRIPTS = {"TypedSource": FIXTURES / "typed_source_fmu.py",
                  "TypedSink": FIXTURES / "typed_sink_fmu.py"}
#: what the C source must compile clean with (the project's standard for C)
C_FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror"]


class NoCompiler(RuntimeError):
    """No C compiler was found (set CC, or install gcc or clang)."""


def compile_typed_echo(library: Path, stop_time: float = ECHO_DEFAULT_STOP_TIME,
                       extra_flags=()) -> Path:
    """Compiles typed_echo.c into the shared library ``library``; ``stop_time`` is the start
    value of the parameter stop_time (a compile-time define)."""
    from cosim.build import fmi_glue
    from cosim.build.native import find_compiler
    compiler = find_compiler()
    if compiler is None:
        raise NoCompiler("no C compiler to build TypedEcho (set CC, or install gcc or clang)")
    defines = [] if stop_time == ECHO_DEFAULT_STOP_TIME else [f"-DECHO_STOP_TIME={stop_time!r}"]
    library.parent.mkdir(parents=True, exist_ok=True)
    result = subprocess.run([compiler, *C_FLAGS, "-shared", "-fPIC", *defines, *extra_flags,
                             f"-I{fmi_glue.SOURCE_DIR}", str(ECHO_SOURCE), "-o", str(library)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compiling {ECHO_SOURCE.name} failed:\n{result.stderr}")
    return library


def build_typed_echo(out_dir, stop_time: float = ECHO_DEFAULT_STOP_TIME,
                     name: str = "TypedEcho", extra_flags=()) -> Path:
    """``out_dir/<name>.fmu``: TypedEcho with its binary for this platform and its source in
    ``sources/``; ``stop_time`` is the start value of its parameter stop_time [s];
    ``extra_flags`` go to the compiler (``-DECHO_RESET_FAILS``: an fmi2Reset that fails)."""
    from cosim.build.native import platform_folder
    out_dir = Path(out_dir)
    folder, suffix = platform_folder()
    stage = out_dir / f"{name}_build"
    library = compile_typed_echo(stage / f"TypedEcho{suffix}", stop_time, extra_flags)
    xml = ECHO_XML.read_text().replace("{STOP_TIME}", repr(float(stop_time)))
    fmu = out_dir / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.write(library, f"binaries/{folder}/{library.name}")
        z.write(ECHO_SOURCE, f"sources/{ECHO_SOURCE.name}")
    return fmu


def build_python_foreign(out_dir) -> dict:
    """``{"TypedSource": path, "TypedSink": path}``, built by ``pythonfmu build`` alone."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    built = {}
    for name, script in PYTHON_SCRIPTS.items():
        result = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script),
                                 "-d", str(out_dir)], capture_output=True, text=True,
                                timeout=300, env=dict(os.environ))
        fmu = out_dir / f"{name}.fmu"
        if result.returncode != 0 or not fmu.is_file():
            raise RuntimeError(f"pythonfmu build -f {script.name} failed:\n"
                               f"{result.stdout}{result.stderr}")
        built[name] = fmu
    return built
