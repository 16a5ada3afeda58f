"""The one root exception of replearn."""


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
