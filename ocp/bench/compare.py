"""Compare two bench runs: what got slower, less accurate, or stopped succeeding."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from .cases import case_key


@dataclass
class Finding:
    """One regression (or improvement) of a case between two runs."""

    id: str
    kind: str        # "slower" | "less accurate" | "status" | "missing" | "faster" | "more accurate"
    old: float | str | None
    new: float | str | None
    ratio: float | None = None

    def line(self) -> str:
        if self.kind in ("slower", "faster"):
            return f"{self.kind:14s} {self.id}: wall {self.old:.4g} s -> {self.new:.4g} s (x{self.ratio:.2f})"
        if self.kind in ("less accurate", "more accurate"):
            return (f"{self.kind:14s} {self.id}: objective error {self.old:.3e} -> {self.new:.3e}"
                    + (f" (x{self.ratio:.3g})" if self.ratio is not None else ""))
        return f"{self.kind:14s} {self.id}: {self.old} -> {self.new}"


def compare(old: Sequence[dict], new: Sequence[dict], slower: float = 1.5, accuracy: float = 10.0,
            min_time: float = 0.05, error_floor: float = 1e-12) -> list[Finding]:
    """Regressions from ``old`` to ``new`` cases (matched by problem/method/settings).

    Parameters
    ----------
    slower : float
        A case is *slower* when new wall time / old wall time > ``slower`` (and the new
        time exceeds ``min_time`` s, below which timings are noise).
    accuracy : float
        A case is *less accurate* when its relative objective error grew by more than this
        factor (errors below ``error_floor`` count as ``error_floor``).
    Returns findings sorted regressions first (status, less accurate, slower), then improvements.
    """
    old_by = {case_key(c): c for c in old}
    out: list[Finding] = []
    for c in new:
        o = old_by.get(case_key(c))
        if o is None:
            continue
        cid = c.get("id", "?")
        if o.get("success") and not c.get("success"):
            out.append(Finding(cid, "status", o.get("status"), c.get("status")))
            continue
        if not (o.get("success") and c.get("success")):
            continue
        eo, en = o.get("objective_error"), c.get("objective_error")
        if eo is not None and en is not None:
            r = max(en, error_floor) / max(eo, error_floor)
            if r > accuracy:
                out.append(Finding(cid, "less accurate", eo, en, r))
            elif r < 1.0 / accuracy:
                out.append(Finding(cid, "more accurate", eo, en, r))
        to, tn = o.get("wall_time_s"), c.get("wall_time_s")
        if to and tn and max(to, tn) > min_time:
            r = tn / to
            if r > slower:
                out.append(Finding(cid, "slower", to, tn, r))
            elif r < 1.0 / slower:
                out.append(Finding(cid, "faster", to, tn, r))
    new_keys = {case_key(c) for c in new}
    for k, o in old_by.items():
        if k not in new_keys:
            out.append(Finding(o.get("id", "?"), "missing", o.get("status"), "not run"))
    order = {"status": 0, "less accurate": 1, "slower": 2, "missing": 3, "more accurate": 4, "faster": 5}
    out.sort(key=lambda f: (order.get(f.kind, 9), f.id))
    return out


REGRESSIONS = ("status", "less accurate", "slower")
