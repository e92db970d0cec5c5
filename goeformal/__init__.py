"""goeformal: exact analysis of timing attacks on goal-oriented communication.

The modules follow the paper's flow, imports pointing one way:
``chains -> scheduling -> eavesdropping -> countermeasures -> game -> experiments -> cli``.
Conventions are in ``docs/model.md``.
"""

__version__ = "0.1.0"
