"""goeformal: exact analysis of timing attacks on goal-oriented communication.

Three layers, imports pointing down only (``docs/architecture.md``):

* core, following the paper: ``chains -> scheduling -> eavesdropping -> countermeasures
  -> game``;
* ``goeformal.studies``: simulations, sweeps, the paper reproduction, game benchmarks,
  plots and files;
* the shell, ``goeformal.cli``.

Conventions are in ``docs/model.md``.
"""

__version__ = "0.1.0"
