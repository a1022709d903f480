"""Typed errors of Monte Carlo campaigns. Each names the offending item (``.item``)."""

from __future__ import annotations

from ..errors import RuntimeElsyncError


class CampaignError(RuntimeElsyncError):
    """A campaign file is malformed; ``item`` names the offending key."""

    def __init__(self, campaign: str, item: str, why: str) -> None:
        self.campaign = campaign
        self.item = item
        super().__init__(f"campaign {campaign!r}: {item}: {why}")


class UnknownCampaignError(RuntimeElsyncError):
    """No campaign file of that name in the campaigns folder."""

    def __init__(self, name: str, known: list[str]) -> None:
        self.name = name
        self.item = name
        self.known = known
        super().__init__(f"unknown campaign {name!r}; known campaigns: {', '.join(known)}")


class UnknownKeyError(CampaignError):
    """A key that the campaign format (or the scenario format, for a dispersed key) lacks."""


class CampaignNameError(CampaignError):
    """The campaign name is not a plain name ``[A-Za-z0-9_-]+``."""


class DistributionError(CampaignError):
    """A distribution is unknown or its parameters are invalid (bounds, sign, finiteness)."""


class DispersionError(CampaignError):
    """A dispersion does not fit its key (mode, nominal value, shape, agents, conflicts)."""


class SweepError(CampaignError):
    """A sweep key or one of its values is invalid."""


class CriteriaError(CampaignError):
    """A pass criterion is unknown or out of range."""


class BaseScenarioError(CampaignError):
    """The base scenario (with the overrides) does not validate."""


class StoreError(RuntimeElsyncError):
    """The results folder cannot be used (not elsync's, another campaign, locked, OS error)."""

    def __init__(self, path: str, why: str) -> None:
        self.item = path
        super().__init__(f"results folder {path}: {why}")


class RerunMismatchError(RuntimeElsyncError):
    """A rerun did not reproduce the stored run bit for bit."""

    def __init__(self, run_id: int, why: str) -> None:
        self.item = f"run {run_id}"
        super().__init__(f"run {run_id} NOT reproduced: {why}")


class SchedulerError(RuntimeElsyncError):
    """A ``--scheduler`` address that is malformed or cannot be reached."""

    def __init__(self, address: str, why: str) -> None:
        self.item = address
        super().__init__(f"--scheduler {address!r}: {why}")
