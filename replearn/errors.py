"""The one root exception of replearn, its warnings, and optional dependencies said by name."""

import importlib
from types import ModuleType


class ReplearnError(Exception):
    """Anything replearn refuses to do, with a message that says what is wrong and how to fix it.

    The command line prints the message on one line and exits with status 2.
    """


class ReplearnWarning(UserWarning):
    """Something replearn can do but advises against (a convergence condition that fails)."""


class UnreachableError(ReplearnError):
    """A posture, surface or path the robot cannot reach (within its joint limits).

    The retry loops that try a smaller path or another start catch this and nothing else.
    """


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the run is (as Ctrl-C is) so that its finished trials are kept."""


def optional_import(module: str, extra: str, what: str) -> ModuleType:
    """``module``, an optional dependency, or a ReplearnError naming the extra that has it.

    ``what`` is what needs it (``--motion with waypoints``); the message is one line:
    ``--motion with waypoints needs ruckig: pip install 'replearn[motion]'.``
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        name = module.split(".")[0]
        raise ReplearnError(f"{what} needs {name}: pip install 'replearn[{extra}]'.") from None
