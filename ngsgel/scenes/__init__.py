"""The paper's benchmarks as scenes: ``ngsgel run SCENE``."""
from importlib import import_module

_MODULES = {"constrained": "constrained", "axon": "axon", "cylinder": "cylinder",
            "beam": "beam", "ph": "ph", "swelling": "swelling"}


def get(name):
    if name not in _MODULES:
        raise ValueError(f"unknown scene '{name}'; scenes are {sorted(_MODULES)}")
    return import_module(f".{_MODULES[name]}", __name__).SCENE


def names():
    return sorted(_MODULES)
