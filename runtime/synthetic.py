"""Synthetic networks: the paper's 7-node network replicated, for benchmarks and tests."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

from .scenario import SCENARIOS, Scenario, from_dict


def paper_like(n_agents: int, depth_chain: bool = False, base: str = "paper_mu1",
               t_final: float | None = None, output: dict[str, Any] | None = None) -> Scenario:
    """A tree of ``n_agents`` agents reusing Table 1's inertias and initial conditions cyclically.

    Default: blocks of the paper's shape (a leader with one follower) plus, with
    ``depth_chain``, every third block's follower has its own follower (depth 3) and leaders
    get a second follower (two children), exercising deep trees and sibling injections.
    """
    raw: dict[str, Any] = tomllib.loads((SCENARIOS / f"{base}.toml").read_text())
    proto = {a["id"]: a for a in raw["agents"]}
    leaders, followers = [1, 2, 3], [4, 5, 6]
    agents, edges = [], []
    nid = 0
    block = 0
    while nid < n_agents:
        lead = nid + 1
        agents.append({**copy.deepcopy(proto[leaders[block % 3]]), "id": lead})
        edges.append([0, lead])
        nid = lead
        prev = lead
        kids = 2 if depth_chain and block % 2 == 1 else 1
        chain = 2 if depth_chain and block % 3 == 2 else 1
        for c in range(kids):
            parent = lead
            for _ in range(chain if c == 0 else 1):
                if nid >= n_agents:
                    break
                nid += 1
                agents.append({**copy.deepcopy(proto[followers[block % 3]]), "id": nid})
                edges.append([parent, nid])
                parent = nid
        del prev
        block += 1
    raw["agents"], raw["edges"] = agents, edges
    if t_final is not None:
        raw["output"]["t_final"] = t_final
    raw["output"].update(output or {})  # e.g. dt, estimates_every of a streamed run
    return from_dict(raw, f"{base}_x{n_agents}")
