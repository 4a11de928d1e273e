"""husky-sim: a headless MuJoCo simulation of a Clearpath Husky A200 and its navigation stack.

`husky_sim.run(scenario, ...)` runs a scenario and returns its RunResult (husky_sim.api); the
policy interface is husky_sim.policy. Both load on first use, so `import husky_sim` (and the
CLI) stays light.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

# Public names -> the module that defines them, imported when first asked for.
_LAZY = {
    "run": "husky_sim.api",
    "RunResult": "husky_sim.results",
    "RunMetrics": "husky_sim.results",
    "Runner": "husky_sim.runner",
    "Policy": "husky_sim.policy",
    "BasePolicy": "husky_sim.policy",
    "PolicyContext": "husky_sim.policy",
    "Observation": "husky_sim.policy",
    "Estimate": "husky_sim.policy",
    "Action": "husky_sim.policy",
    "Event": "husky_sim.policy",
    "RobotGeometry": "husky_sim.policy",
    "Twist": "husky_sim.types",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'husky_sim' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(__all__)
