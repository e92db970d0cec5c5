"""JSON-ready reports of one schedule and one episode (the CLI's ``schedule`` and
``leakage`` commands print them)."""

from __future__ import annotations

from typing import Any

import numpy as np

from goeformal._validation import check_choice, check_int
from goeformal.chains import MarkovSource
from goeformal.eavesdropping import Smoother
from goeformal.scheduling import SchedulingProblem, schedule_baselines
from goeformal.studies.episodes import simulate

__all__ = ["leakage_report", "schedule_report"]


def schedule_report(problem: SchedulingProblem) -> dict[str, Any]:
    """Bob's MPI schedule ``σ``, its rate and ``H(τ)``, and the best periodic polling, with
    MPI's convergence record. ``expected_reward`` is the exact long-run average reward."""
    base = schedule_baselines(problem)
    res, m, pm = base.mpi, base.mpi_metrics, base.pp_metrics
    return {
        "sigma": res.sigma.tolist(),
        "transmission_rate": m.transmission_rate,
        "entropy_tau": m.entropy_tau,
        "pp_period": base.period,
        "expected_reward": {"mpi": m.average_reward, "pp": pm.average_reward},
        "discounted_value": {"mpi": m.discounted_value, "pp": pm.discounted_value},
        "bob_accuracy": {"mpi": m.bob_accuracy, "pp": pm.bob_accuracy},
        "mpi_iterations": res.iterations,
        "mpi_converged": res.success,
        "mpi_tolerance": res.tolerance,
        "mpi_message": res.message,
        "bellman_residual": res.bellman_residual,
        "gamma": problem.gamma,
        "beta": problem.beta,
        "t_max": problem.t_max,
    }


def leakage_report(
    problem: SchedulingProblem,
    *,
    policy: str,
    D: int,
    n_steps: int,
    seed: int,
    smoother: Smoother = "exact",
) -> dict[str, Any]:
    """Eve's leakage ``L_E(n; D)`` over one simulated episode of Bob's ``policy``
    (``"mpi"`` or ``"pp"``), with the episode's summary metrics."""
    check_choice(policy, "policy", ("mpi", "pp"))
    seed = check_int(seed, "seed", low=0)
    base = schedule_baselines(problem)
    pol = base.sigma if policy == "mpi" else base.pp
    src: MarkovSource = problem.source
    res = simulate(src, pol, n_steps, np.random.default_rng(seed), beta=problem.beta, D=D,
                   smoother=smoother)
    s = res.summary()
    return {
        "mean_leakage": s["mean_leakage"],
        "max_leakage": s["max_leakage"],
        "eve_accuracy": s["eve_accuracy"],
        "bob_accuracy": s["bob_accuracy"],
        "mean_reward": s["mean_reward"],
        "transmission_rate": s["transmission_rate"],
        "policy": policy,
        "sigma": pol.sigma.tolist(),
        "smoother": smoother,
        "leakage": res.leakage.tolist(),
    }
