"""Small helpers to drive an FMU through fmpy's low-level API in tests."""
import shutil

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.engine.fmu import Callbacks


class Instance:
    """One FMU instance with its value references and the log messages it sent."""

    def __init__(self, path, name="instance"):
        self.md = read_model_description(str(path))
        self.unzip = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []

        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self._callbacks = Callbacks(
            lambda _name, status, _category, message: self.messages.append((status, message)))
        self.slave.instantiate(loggingOn=True, callbacks=self._callbacks.struct)

    def init(self, start=0.0, **values):
        self.slave.setupExperiment(startTime=start)
        self.set(**values)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        return self

    def set(self, **values):
        for name, value in values.items():
            if isinstance(value, bool):
                self.slave.setBoolean([self.vr[name]], [value])
            else:
                self.slave.setReal([self.vr[name]], [float(value)])

    def get(self, *names):
        return self.slave.getReal([self.vr[n] for n in names])

    def errors(self):
        return [m for status, m in self.messages if status >= 3]

    def close(self, terminate=True):
        try:
            if terminate:
                self.slave.terminate()
        finally:
            self.slave.freeInstance()
            self._callbacks.close()
            shutil.rmtree(self.unzip, ignore_errors=True)


def clean_python_path(tmp_path):
    """A folder with links to fmpy and what it and the FMUs need, nothing else: put it on
    ``sys.path`` of a ``python -I -S`` child to prove an FMU needs nothing of this project."""
    from pathlib import Path

    import attr
    import attrs
    import fmpy
    import lxml
    import numpy
    deps = Path(tmp_path) / "deps"
    deps.mkdir()
    for mod in (fmpy, numpy, lxml, attrs, attr):
        src = Path(mod.__file__).parent
        (deps / src.name).symlink_to(src)
        libs = src.parent / f"{src.name}.libs"
        if libs.exists():
            (deps / libs.name).symlink_to(libs)
    return deps
