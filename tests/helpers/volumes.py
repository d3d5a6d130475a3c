"""The snow volume books: what was emitted or eroded went somewhere."""

from collections.abc import Mapping

import snow_core


def closes(volume: Mapping[str, float] | snow_core.StageStats) -> float:
    """Relative residual of emitted + eroded = deposited + left + discarded + in flight + sliding.

    Takes the core's stage stats (``snow_core.StageStats``) or a stats.json stage's ``volume``
    (a dict with the same names).
    """
    if isinstance(volume, snow_core.StageStats):
        volume = volume.as_dict()
    gained = volume["emitted"] + volume["eroded"]
    spent = volume["deposited"] + volume["left"] + volume["discarded"] + volume["inFlight"]
    return abs(gained - spent - volume["sliding"]) / max(gained, 1e-12)
