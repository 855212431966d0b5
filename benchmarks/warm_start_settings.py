"""IPOPT's warm-start settings on the quadrotor's moved targets, against cold solves.

Usage::

    PYTHONPATH=. python benchmarks/warm_start_settings.py [--methods lg:30:1,lg:20:2] [--replans 8]
        [--seed 0] [--max-move 0.1] [--settings JSON] [--cold JSON]

For each method (``transcription:nodes:intervals``; LG 30 x 1 is the quadrotor's default, ocpkit's
default mesh) the quadrotor is solved at its target (2, 100, 100); then ``--replans`` targets, each
coordinate moved by a uniform factor in [1 - max_move, 1 + max_move] (seed 0: the targets of
``benchmarks/prepared_resolve.py``), are solved

* cold: ``ocp.solve`` of the problem with the new target from its own guess (the backend's defaults,
  or each of ``--cold``'s option sets);
* on one ``ocp.prepare`` plan per setting, chained: each replan from the previous replan's solution
  (``plan.solve(final=..., guess=previous)``), and also each from the original target's solution
  (``from first``): a setting is ``{"warm_start": bool, IPOPT options...}``; ``warm_start=True``
  is IPOPT's warm-start mode with the previous solution's multipliers, ``False`` the primal guess.

IPOPT iterations only (deterministic, no timing).  A negative count is a solve that did not end
``optimal``; the totals add the absolute values.  Prints one markdown row per setting.
"""

from __future__ import annotations

import argparse
import json
import warnings

import numpy as np

import ocp
from problems.quadrotor import CONDITION_I, Quadrotor

PUSHES = ("warm_start_bound_push", "warm_start_mult_bound_push", "warm_start_bound_frac",
          "warm_start_slack_bound_push", "warm_start_slack_bound_frac")


def default_settings() -> list[dict]:
    out = [{"warm_start": False}, {"warm_start": True}]
    for mu in (1e-6, 1e-5, 1e-4, 1e-3):
        for push in (1e-9, 1e-6, 1e-3):
            out.append({"warm_start": True, "mu_strategy": "monotone", "mu_init": mu, **{k: push for k in PUSHES}})
    return out


def signed(sol) -> int:
    its = int(sol.stats["iterations"])
    return its if sol.status == "optimal" else -its


def run_method(method: dict, targets, settings, cold_settings) -> None:
    base = np.array(CONDITION_I)
    first = ocp.solve(Quadrotor(target=tuple(base)), verify=False, **method)
    label = f"{method['transcription'].upper()} {method['nodes']} x {method['intervals']}"
    print(f"\n{label}: the original target {first.stats['iterations']} iterations ({first.status})\n")
    print("| start | settings | chained: iterations per replan | total | from first: per replan | total |")
    print("|---|---|---|---|---|---|")
    for options in cold_settings:
        cold = [signed(ocp.solve(Quadrotor(target=tuple(t)), verify=False, options=options, **method))
                for t in targets]
        desc = ", ".join(f"{k}={v}" for k, v in options.items()) or "the backend's defaults"
        print(f"| cold | {desc} | {cold} | {sum(map(abs, cold))} | | |", flush=True)
    for setting in settings:
        opts = dict(setting)
        warm = bool(opts.pop("warm_start"))
        plan = ocp.prepare(Quadrotor(target=tuple(base)), warm_start=warm, **method, **opts)
        chained, prev = [], first
        for t in targets:
            s = plan.solve(final=dict(zip("xyz", t)), guess=prev, verify=False)
            chained.append(signed(s))
            prev = s if s.success else prev
        fresh = [signed(plan.solve(final=dict(zip("xyz", t)), guess=first, verify=False)) for t in targets]
        desc = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in opts.items()) or "-"
        print(f"| {'warm' if warm else 'primal'} | {desc} | {chained} | {sum(map(abs, chained))} | {fresh} | "
              f"{sum(map(abs, fresh))} |", flush=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="lg:30:1,lg:20:2")
    ap.add_argument("--replans", type=int, default=8)
    ap.add_argument("--max-move", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--settings", default=None, help="JSON list of settings (default: default_settings())")
    ap.add_argument("--cold", default="[{}]", help="JSON list of IPOPT options of the cold solves (default: [{}])")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from ocp.bench.report import versions

    rng = np.random.default_rng(a.seed)
    base = np.array(CONDITION_I)
    targets = [base * (1 + rng.uniform(-a.max_move, a.max_move, 3)) for _ in range(a.replans)]
    settings = json.loads(a.settings) if a.settings else default_settings()
    print(f"commit {versions()['ocpkit_commit']}; {a.replans} targets moved by up to {a.max_move:g} (seed {a.seed})")
    for m in a.methods.split(","):
        tr, n, k = m.split(":")
        run_method({"transcription": tr, "nodes": int(n), "intervals": int(k), "solver": "ipopt"}, targets, settings,
                   json.loads(a.cold))


if __name__ == "__main__":
    main()
