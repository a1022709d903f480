"""Validation of the communication graph: a directed tree rooted at node 0 (the reference)."""

from __future__ import annotations

from collections.abc import Sequence

from .errors import (
    CycleError,
    DuplicateEdgeError,
    GraphError,
    MultiplePredecessorsError,
    OrphanError,
    SelfLoopError,
    UnknownNodeError,
)


def tree(scenario: str, edges: Sequence[Sequence[int]], agents: Sequence[int]
         ) -> tuple[dict[int, int], list[int]]:
    """Check ``edges`` (pairs (from, to)) over nodes {0} + ``agents``.

    Returns (predecessor of each agent, agents in breadth-first order from node 0). Raises a
    GraphError subclass naming the first offending edge or node.
    """
    known = {0, *agents}
    seen: set[tuple[int, int]] = set()
    pred: dict[int, int] = {}
    for k, e in enumerate(edges):
        item = f"edges[{k}]"
        if (not isinstance(e, (list, tuple)) or len(e) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) for v in e)):
            raise GraphError(scenario, item, f"an edge is a pair of integer node ids, got {e!r}")
        a, b = int(e[0]), int(e[1])
        if a == b:
            raise SelfLoopError(scenario, f"{item} = [{a}, {b}]", "self-loop")
        if (a, b) in seen:
            raise DuplicateEdgeError(scenario, f"{item} = [{a}, {b}]", "duplicate edge")
        seen.add((a, b))
        for v in (a, b):
            if v not in known:
                raise UnknownNodeError(scenario, f"{item} = [{a}, {b}]",
                                       f"node {v} has no [[agents]] entry")
        if b == 0:
            raise CycleError(scenario, f"{item} = [{a}, {b}]",
                             "node 0 is the reference (root) and cannot have a predecessor")
        if b in pred:
            raise MultiplePredecessorsError(scenario, f"node {b}",
                                            f"two predecessors ({pred[b]} and {a})")
        pred[b] = a
    for a in agents:
        if a not in pred:
            raise OrphanError(scenario, f"node {a}", "no predecessor (not reachable from node 0)")
    # Every agent has exactly one predecessor, so an agent not reached from node 0 lies on a
    # cycle or below one: one breadth-first pass (O(N)) decides, a walk names the cycle.
    children: dict[int, list[int]] = {0: []}
    for b in sorted(pred):
        children.setdefault(pred[b], []).append(b)
    order: list[int] = []
    frontier = [0]
    while frontier:
        nxt = []
        for v in frontier:
            nxt.extend(children.get(v, []))
        order.extend(nxt)
        frontier = nxt
    if len(order) != len(pred):
        reached = set(order)
        start = min(a for a in agents if a not in reached)
        walk: list[int] = []
        pos: dict[int, int] = {}
        v = start
        while v not in pos:
            pos[v] = len(walk)
            walk.append(v)
            v = pred[v]
        cyc = walk[pos[v]:]
        head = min(cyc)
        k = cyc.index(head)
        cyc = cyc[k:] + cyc[:k]
        raise CycleError(scenario, f"node {head}",
                         "on a cycle: " + " -> ".join(map(str, [head, *cyc[:0:-1], head])))
    return pred, order
