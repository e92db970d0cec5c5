"""The price of stationarity: v_history - v_stationary over random games.

Run: python docs/scripts/price_of_stationarity.py  (about 15 s). Solves 40 random tiny
games in both of Bob's classes (``goeformal.studies.game.price_of_stationarity``,
``seed = 2026``), writes every row and a summary to
docs/data/price_of_stationarity.json and prints the summary (used in docs/game.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from goeformal.studies.files import write_json
from goeformal.studies.game import price_of_stationarity

OUT = Path(__file__).resolve().parents[1] / "data" / "price_of_stationarity.json"
TOL = 1e-7


def main(n_games: int = 40, seed: int = 2026) -> dict:
    rows = price_of_stationarity(n_games, seed)
    price = np.array([r["price"] for r in rows])
    pos = [r for r in rows if r["price"] > TOL]
    top = max(rows, key=lambda r: r["price"])
    map_gain = [r["eve_map_stationary"] - r["eve_blind"] for r in rows]
    summary = {
        "n_games": len(rows),
        "seed": seed,
        "all_certified": all(r["certified"] for r in rows),
        "history_never_below_stationary": bool(price.min() >= -TOL),
        "min_price": float(price.min()),
        "positive_price": len(pos),
        "mean_price": float(price.mean()),
        "max_price": float(price.max()),
        "largest": {k: top[k] for k in ("game", "n_states", "t_max", "horizon", "D", "beta",
                                        "epsilon", "P", "mu0", "v_stationary", "v_history",
                                        "price", "description")},
        "positive_with_witness": sum(r["features"]["witnesses"] > 0 for r in pos),
        "positive_randomising": sum(r["features"]["randomised"] > 0 for r in pos),
        "positive_with_early_stop": sum(r["features"]["stops_early"] > 0 for r in pos),
        "positive_clock": sum(bool(r["features"]["clock_states"]) for r in pos),
        "positive_memory": sum(bool(r["features"]["memory_pairs"]) for r in pos),
        "eve_map_equals_blind_at_stationary": sum(abs(g) <= 1e-9 for g in map_gain),
        "eve_map_above_blind_at_stationary": [
            {"game": r["game"], "epsilon": r["epsilon"], "beta": r["beta"],
             "eve_map_stationary": r["eve_map_stationary"], "eve_blind": r["eve_blind"]}
            for r, g in zip(rows, map_gain, strict=True) if g > 1e-9
        ],
    }
    write_json({"summary": summary, "rows": rows}, OUT)
    return summary


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
