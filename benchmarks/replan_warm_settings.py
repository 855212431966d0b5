"""Why the quadrotor's prepared re-solve is not 3x faster: IPOPT's iterations per warm-start setting.

Run: ``PYTHONPATH=. python benchmarks/replan_warm_settings.py [--replans 8] [--seed 0]``.

The replans of ``benchmarks/prepared_resolve.py`` (LG 20, the target moved by up to 10 %,
seed 0), each solved on one ``ocp.prepare`` plan per setting, chained from the previous
replan's solution as there.  Counts IPOPT iterations only (deterministic; no timing), against
the cold solves from the problem's guess:

* the primal guess (``warm_start=False``) with IPOPT's ``mu_strategy``, ``mu_init`` and
  ``bound_push = bound_frac``;
* IPOPT's warm-start mode with the multipliers, ``mu_strategy``, ``mu_init`` and every
  ``warm_start_*_push`` / ``_frac`` at one value;
* the previous solution's primal guess shifted towards the new target (``--shifts``): the
  positions moved by ``s(t) * delta`` with ``s`` linear or smoothstep in time, the velocities
  by its derivative, optionally time scaled by the ratio of the distances.

A negative count is a solve that did not end optimal.  docs/benchmarks.md ("Prepared
re-solves") has a run.
"""

from __future__ import annotations

import argparse
import itertools
import warnings

import numpy as np

import ocp
from problems.quadrotor import CONDITION_I, Quadrotor

METHOD = dict(transcription="lg", nodes=20, solver="ipopt")


def primal_settings():
    for ms, mu, bp in itertools.product(("adaptive", "monotone"), (1e-1, 1e-2, 1e-3), (1e-2, 1e-4)):
        yield False, dict(mu_strategy=ms, mu_init=mu, bound_push=bp, bound_frac=bp)


def warm_settings():
    keys = ("warm_start_bound_push", "warm_start_mult_bound_push", "warm_start_bound_frac",
            "warm_start_slack_bound_push", "warm_start_slack_bound_frac")
    for ms, mu, bp in itertools.product(("adaptive", "monotone"), (1e-6, 1e-4, 1e-3), (1e-9, 1e-6, 1e-3)):
        yield True, dict(mu_strategy=ms, mu_init=mu, **{k: bp for k in keys})


def shifted(sol, old, new, smooth: bool, time_scale: bool) -> dict:
    """The primal guess of ``sol`` moved from target ``old`` to ``new``."""
    g = sol.as_guess()
    t = np.asarray(g["t"])
    T = g["tf"] - g["t0"]
    s = (t - g["t0"]) / T
    fac = float(np.linalg.norm(new) / np.linalg.norm(old)) if time_scale else 1.0
    g["t"], g["tf"] = g["t0"] + (t - g["t0"]) * fac, g["t0"] + T * fac
    b = 3 * s ** 2 - 2 * s ** 3 if smooth else s
    db = (6 * s - 6 * s ** 2 if smooth else np.ones_like(s)) / (T * fac)
    for i, n in enumerate("xyz"):
        d = float(new[i] - old[i])
        g["states"][n] = np.asarray(g["states"][n]) + b * d
        g["states"]["v" + n] = np.asarray(g["states"]["v" + n]) / fac + db * d
    return g


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replans", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-grid", action="store_true")
    ap.add_argument("--shifts", action="store_true", help="also the shifted primal guesses")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    base = np.array(CONDITION_I)
    rng = np.random.default_rng(a.seed)
    targets = [base * (1 + rng.uniform(-0.1, 0.1, 3)) for _ in range(a.replans)]
    first = ocp.solve(Quadrotor(target=tuple(base)), verify=False, **METHOD)
    cold = [ocp.solve(Quadrotor(target=tuple(t)), verify=False, **METHOD).stats["iterations"] for t in targets]
    print(f"| start | settings | iterations per replan | total |\n|---|---|---|---|\n"
          f"| cold (the problem's guess) | IPOPT's defaults | {cold} | {sum(cold)} |")
    if not a.skip_grid:
        for warm, opts in itertools.chain(primal_settings(), warm_settings()):
            plan = ocp.prepare(Quadrotor(target=tuple(base)), warm_start=warm, **METHOD, **opts)
            its, prev = [], first
            for t in targets:
                s = plan.solve(final=dict(zip("xyz", t)), guess=prev, verify=False)
                its.append(s.stats["iterations"] if s.success else -s.stats["iterations"])
                prev = s if s.success else prev
            label = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in opts.items())
            print(f"| {'warm' if warm else 'primal'} | {label} | {its} | {sum(map(abs, its))} |", flush=True)
    if a.shifts:
        plan = ocp.prepare(Quadrotor(target=tuple(base)), warm_start=False, **METHOD)
        for smooth, scale in itertools.product((False, True), (False, True)):
            its = []
            for t in targets:       # each from the original target's solution
                s = plan.solve(final=dict(zip("xyz", t)), guess=shifted(first, base, t, smooth, scale),
                               verify=False)
                its.append(s.stats["iterations"] if s.success else -s.stats["iterations"])
            label = f"{'smoothstep' if smooth else 'linear'} shift{', time scaled' if scale else ''}"
            print(f"| primal, shifted | {label} | {its} | {sum(map(abs, its))} |", flush=True)
        its = [plan.solve(final=dict(zip("xyz", t)), guess=first, verify=False).stats["iterations"]
               for t in targets]
        print(f"| primal, not shifted | (the same starts) | {its} | {sum(its)} |")


if __name__ == "__main__":
    main()
