"""Typed errors: every failure a user can cause names the bad value and the accepted ones."""

from __future__ import annotations

from collections.abc import Iterable


class SeqReachError(Exception):
    """Base class of every error this suite raises on purpose."""


class UnknownArmError(SeqReachError, KeyError):
    """An arm name that is not in the arm table."""

    def __init__(self, name: object, known: Iterable[str]):
        self.name = name
        self.known = tuple(known)
        super().__init__(f"unknown arm {name!r}; known arms: {', '.join(self.known)}")

    def __str__(self) -> str:  # KeyError would repr() the message
        return self.args[0]


class InvalidDepthError(SeqReachError, ValueError):
    """A task depth K that is not an int in 1..MAX_DEPTH."""

    def __init__(self, depth: object, max_depth: int):
        self.depth = depth
        super().__init__(f"depth K must be an int >= 1 and <= {max_depth}, got {depth!r} ({type(depth).__name__})")


class RegisteredDepthError(SeqReachError, ValueError):
    """A ``depth=`` keyword that contradicts the depth (and TimeLimit) an id is registered for."""


class InvalidArgumentError(SeqReachError, ValueError):
    """An env argument out of its accepted range (non-finite, negative, unknown render mode ...)."""


class InvalidTypeError(SeqReachError, TypeError):
    """An argument of the wrong type (an object that is not what the call works on)."""


class CacheFormatError(SeqReachError, ValueError):
    """A cache or result file whose contents are not what the suite writes there."""


class ResetNeededError(SeqReachError, RuntimeError):
    """``step()`` before the first ``reset()`` or after the episode ended."""


class RenderUnavailableError(SeqReachError, RuntimeError):
    """A render mode this machine cannot provide (``human`` without a display)."""


class ModelCompileError(SeqReachError, ValueError):
    """A Menagerie model that loads but does not compile, or lacks what the arm spec names."""


class InvalidActionError(SeqReachError, ValueError):
    """An action of the wrong shape or dtype, or with NaN/inf entries."""


class ModelNotFoundError(SeqReachError, FileNotFoundError):
    """A Menagerie model that could be neither found offline nor downloaded."""


class WorkspaceSamplingError(SeqReachError, RuntimeError):
    """Target sampling could not satisfy the task's constraints for an arm."""


class DemoFormatError(SeqReachError, ValueError):
    """A demonstration file that is corrupt, truncated or of the wrong format."""


class UnknownWrapperError(SeqReachError, KeyError):
    """An agent-view (wrapper) name that is not in the wrapper table."""

    def __init__(self, name: object, known: Iterable[str]):
        self.name = name
        self.known = tuple(known)
        super().__init__(f"unknown wrapper {name!r}; known wrappers: {', '.join(self.known)}")

    def __str__(self) -> str:
        return self.args[0]


class UnknownEnvIdError(SeqReachError, KeyError):
    """A string that is not a SeqReach env id (``SeqReach-<arm>-K<n>[-<view>]-v0``)."""

    def __str__(self) -> str:
        return self.args[0]


class PlanMismatchError(SeqReachError, ValueError):
    """A plan whose subgoals do not match the task it is used on."""


class CodebookError(SeqReachError, ValueError):
    """Latent centroids or token bins of the wrong shape or value."""


class DemoMismatchError(SeqReachError, ValueError):
    """Demonstrations that do not fit the env id they are used with (or none at all)."""


class AgentEnvMismatchError(SeqReachError, ValueError):
    """An agent asked to act in an env (arm, depth or observation view) it cannot serve."""


class MorphologyMismatchError(AgentEnvMismatchError):
    """A per-morphology policy asked to act on another body: dimensionally inapplicable (the zero line)."""


class CheckpointError(SeqReachError, ValueError):
    """A checkpoint that is corrupt, truncated, not ours, or of another agent kind or arm."""


class ExpertFailureError(SeqReachError, RuntimeError):
    """The expert succeeds too rarely on a task to collect the demonstrations asked for."""


class PluginError(SeqReachError, RuntimeError):
    """An outside agent plugin that cannot be loaded, raised, returned no agent, or acted wrongly in a cell."""


class MissingDependencyError(SeqReachError, ImportError):
    """An optional package a feature needs is not installed; the message gives the install line for this stack."""
