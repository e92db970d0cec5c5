"""Studies: everything that runs experiments on the core (``docs/architecture.md``).

* :mod:`~goeformal.studies.episodes`: the episode simulator, configurations and sweeps;
* :mod:`~goeformal.studies.reproduce`: the paper reproduction as one call,
  :func:`reproduce`;
* :mod:`~goeformal.studies.game`: benchmarks of Bob's schedulers against the game value,
  and the Theorem 1 scaling study;
* :mod:`~goeformal.studies.plots`: the paper's figures;
* :mod:`~goeformal.studies.files`: atomic file writing.

Studies import the core; the core never imports studies.
"""

from goeformal.studies.episodes import (
    Config,
    EpisodeResult,
    Setting,
    run_episodes,
    simulate,
)
from goeformal.studies.reproduce import Reproduction, reproduce

__all__ = ["Config", "EpisodeResult", "Reproduction", "Setting", "reproduce", "run_episodes",
           "simulate"]
