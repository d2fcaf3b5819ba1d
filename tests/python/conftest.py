"""Shared fixtures of the FMU tests: the built stopgo.fmu and instances of it.

The FMU is built (or found up to date) by `bash fmu/build.sh`, which prints
its path; STOPGO_FMU overrides that with an already built file. A build
failure fails every test that needs the FMU, loudly.
"""

import ctypes
import os
import pathlib
import subprocess

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy import extract

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fmu_path():
    given = os.environ.get("STOPGO_FMU")
    if given:
        path = pathlib.Path(given)
        assert path.is_file(), f"STOPGO_FMU={given} is not a file"
        return str(path)
    done = subprocess.run(
        ["bash", str(ROOT / "fmu" / "build.sh")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, f"fmu/build.sh failed:\n{done.stdout}\n{done.stderr}"
    path = pathlib.Path(done.stdout.strip().splitlines()[-1])
    assert path.is_file(), f"fmu/build.sh printed {path}, which does not exist"
    return str(path)


@pytest.fixture(scope="session")
def stopgo_exe():
    """The CLI, built by `cargo build -p stopgo-host` (quick when up to date)."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    done = subprocess.run(["cargo", "build", "-q", "-p", "stopgo-host"], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    exe = target / "debug" / "stopgo"
    assert exe.is_file(), exe
    return exe


@pytest.fixture(scope="session")
def model_description(fmu_path):
    return read_model_description(fmu_path)


@pytest.fixture(scope="session")
def unzipped(fmu_path, tmp_path_factory):
    return extract(fmu_path, unzipdir=str(tmp_path_factory.mktemp("stopgo_fmu")))


class Messages:
    """Log messages an instance sent: (status, category, text)."""

    def __init__(self):
        self.entries = []

    def texts(self, category=None):
        return [t for (_, c, t) in self.entries if category is None or c == category]


class Slave:
    """One FMU instance through fmpy's FMU2Slave, with a capturing logger
    and helpers addressed by variable name."""

    def __init__(self, md, unzipdir, name="stopgo", logging_on=False):
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.messages = Messages()

        def log(env, instance, status, category, message):
            self.messages.entries.append(
                (status, category.decode(), message.decode())
            )

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        self._calloc = fmi2CallbackAllocateMemoryTYPE(lambda n, s: libc.calloc(n, s))
        self._free = fmi2CallbackFreeMemoryTYPE(lambda p: libc.free(p))
        self.callbacks.allocateMemory = self._calloc
        self.callbacks.freeMemory = self._free
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.freed = False
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setString([v.valueReference], [value])

    def initialize(self, start_time=0.0, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def reals(self, names):
        return self.fmu.getReal([self.vr(n) for n in names])

    def real(self, name):
        return self.reals([name])[0]

    def integer(self, name):
        return self.fmu.getInteger([self.vr(name)])[0]

    def free(self):
        self.freed = True
        self.fmu.freeInstance()


def instances(cls, *args):
    """A fixture body: yields a factory of `cls(*args, **kwargs)` instances and,
    after the test, frees every one the test left live."""
    made = []

    def make(**kwargs):
        s = cls(*args, **kwargs)
        made.append(s)
        return s

    yield make
    for s in made:
        if not s.freed:
            s.free()


@pytest.fixture
def slave(model_description, unzipped):
    yield from instances(Slave, model_description, unzipped)
