"""Typed errors of the runtime. Each names the offending item (``.item``)."""

from __future__ import annotations

from elsync.derive.errors import ElsyncError


class RuntimeElsyncError(ElsyncError):
    """Base class of every error the runtime raises."""


class ScenarioError(RuntimeElsyncError):
    """A scenario file is malformed; ``item`` names the offending key or node."""

    def __init__(self, scenario: str, item: str, why: str) -> None:
        self.scenario = scenario
        self.item = item
        super().__init__(f"scenario {scenario!r}: {item}: {why}")


class ScenarioFileError(RuntimeElsyncError):
    """A scenario given as a file path (``*.toml`` or a path with a folder) that cannot be read
    as one."""

    def __init__(self, path: str, why: str, known: list[str]) -> None:
        self.item = path
        self.known = known
        super().__init__(f"scenario file {path}: {why} (a shipped scenario is given by its "
                         f"name: {', '.join(known)})")


class UnknownScenarioError(RuntimeElsyncError):
    """No scenario file of that name in the scenarios folder."""

    def __init__(self, name: str, known: list[str]) -> None:
        self.name = name
        self.item = name
        self.known = known
        super().__init__(f"unknown scenario {name!r}; known scenarios: {', '.join(known)}")


class GraphError(ScenarioError):
    """The communication graph is not a directed tree rooted at node 0."""


class CycleError(GraphError):
    """The edges contain a directed cycle."""


class SelfLoopError(GraphError):
    """An edge goes from a node to itself."""


class MultiplePredecessorsError(GraphError):
    """A node has two predecessors."""


class DuplicateEdgeError(GraphError):
    """The same edge is listed twice."""


class OrphanError(GraphError):
    """An agent is not reachable from node 0 (no predecessor)."""


class UnknownNodeError(GraphError):
    """An edge names a node that has no agent entry (or an agent is never used)."""


class LeadersOnlyError(ScenarioError):
    """The graph has a follower edge (a node whose predecessor is not node 0) but the system's
    library is leaders-only (layout.json ``"follower": null``): the follower law needs
    cross-agent regressors that have no finite form. ``item`` names the edge, ``regressors``
    the missing regressors."""

    def __init__(self, scenario: str, item: str, regressors: list[str], reason: str) -> None:
        self.regressors = regressors
        super().__init__(scenario, item,
                         f"a follower edge, but the system's library is leaders-only: no "
                         f"follower law without the regressor(s) {', '.join(regressors)} "
                         f"({reason}); connect every agent to node 0")


class ParameterError(ScenarioError):
    """A numeric parameter is out of range or has the wrong shape."""


class VectorLengthError(ParameterError):
    """A vector has the wrong number of entries."""


class InertiaError(ParameterError):
    """An inertia matrix is not symmetric or not positive definite."""


class LimitError(ParameterError):
    """tau_max, delta or mu out of range (tau_max > 0, 0 < delta < tau_max, mu >= 0)."""


class BuildError(RuntimeElsyncError):
    """The runtime library could not be compiled."""

    def __init__(self, system: str, detail: str) -> None:
        self.item = system
        self.detail = detail
        super().__init__(f"building the runtime for {system!r} failed: {detail}")


class SimulationError(RuntimeElsyncError):
    """The integration stopped (library status, step-size underflow, too many steps)."""

    def __init__(self, item: str, why: str, t: float) -> None:
        self.item = item
        self.t = t
        super().__init__(f"simulation stopped at t = {t:.6g} s: {item}: {why}")


class SizeLimitError(ScenarioError):
    """A scenario exceeds a size bound (file size, agents, stored samples); names the bound."""


class StructureError(ScenarioError):
    """``[estimates] structure`` is not one of the system's structures (``known`` lists them)."""

    def __init__(self, scenario: str, name: object, known: list[str]) -> None:
        self.known = known
        super().__init__(scenario, "estimates.structure",
                         f"unknown structure {name!r}; known structures: {', '.join(known)}")


class UnprovedStructureError(ScenarioError):
    """``[estimates] structure`` names a structure under which required proofs fail (layout.json
    ``unproved``); ``[estimates] allow_unproved = true`` runs it anyway (recorded in
    metrics.json). ``checks`` lists the failing checks."""

    def __init__(self, scenario: str, structure: str, checks: list[str]) -> None:
        self.checks = checks
        super().__init__(scenario, "estimates.structure",
                         f"structure {structure!r} is not proved for this system: "
                         f"{', '.join(checks)} fail under it (derivation.md); set "
                         "[estimates] allow_unproved = true to run it anyway")


class GainFormError(ParameterError):
    """``gains.Lambda`` is not admitted by the system's Lambda form (layout.json
    ``gains[lambda].form``, derive/mechanics/gain_form.py): e.g. differing entries for a system
    proved only for Lambda = lambda I."""


class SystemNotFoundError(RuntimeElsyncError):
    """A scenario's ``system`` is neither a registered system nor a folder holding an elsync
    layout; or the registered system's generated folder is missing (names the make command)."""

    def __init__(self, system: str, why: str) -> None:
        self.item = system
        super().__init__(f"system {system!r}: {why}")


class OutputError(RuntimeElsyncError):
    """An output folder cannot be (re)placed: not elsync's, outside the output root, or an OS
    error (read-only, disk full). ``item`` is the path."""

    def __init__(self, path: object, why: str) -> None:
        self.item = str(path)
        super().__init__(f"output {str(path)!r}: {why}")


class FlightError(RuntimeElsyncError):
    """The flight loop cannot run or its controller broke the protocol (a frame of the wrong
    size, a configuration the controller refuses, a board that stopped answering)."""

    def __init__(self, item: str, why: str) -> None:
        self.item = item
        super().__init__(f"flight loop: {item}: {why}")
