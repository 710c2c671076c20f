"""Run status: the codes a step can be refused with, the quantities they name, and the report.

A run carries a :class:`~pecm_jax.integrate.Status` of int32 arrays. Its ``code`` is a
:class:`Code` and its ``quantity`` a :class:`Quantity`; both are ``enum.IntEnum`` s, so they
compare equal to the integers stored in the arrays and are written to JSON as those integers.
:func:`report` turns a Status into the dict that :class:`~pecm_jax.driver.Result` carries and
:func:`describe` writes it as one line; every driver, table and figure of the package writes a
status through these two.
"""

from __future__ import annotations

import enum
import math

import numpy as np

__all__ = ["Code", "Quantity", "report", "step_limit_report", "describe"]


class Code(enum.IntEnum):
    """Why a run stopped. ``STEP_LIMIT`` is the driver's (the step limit came before t_end);
    the others are set inside the step by :func:`pecm_jax.integrate.step`."""

    STEP_LIMIT = -1
    OK = 0
    OVERFLOW = 1
    NONFINITE = 2
    RHO_NONPOS = 3
    E_NEG = 4
    DT_COLLAPSE = 5
    WALL_CROSSED = 6

    @property
    def text(self) -> str:
        """The code in words (the ``name`` of a :func:`report`)."""
        return _TEXT[self]


_TEXT = {Code.STEP_LIMIT: "step limit", Code.OK: "ok", Code.OVERFLOW: "neighbour overflow",
         Code.NONFINITE: "non-finite value", Code.RHO_NONPOS: "density <= 0",
         Code.E_NEG: "state outside its EOS domain (e.g. e < 0 in an ideal gas)",
         Code.DT_COLLAPSE: "time step collapsed below 1e-6 of the first",
         Code.WALL_CROSSED: "a cloud crossed a wall"}


class Quantity(enum.IntEnum):
    """The quantity a refused step names: a cloud field, the time step, or the pair count."""

    X = 0
    V = 1
    RHO = 2
    E = 3
    H = 4
    DT = 5
    PAIRS = 6

    @property
    def label(self) -> str:
        """The field's name in :class:`~pecm_jax.state.Clouds` (``'rho'``, ``'dt'``, …)."""
        return self.name.lower()


def report(status, clouds=None, method: str = "") -> dict:
    """A :class:`~pecm_jax.integrate.Status` as a dict: ``code`` (a :class:`Code`) and ``name``;
    for a refused step also where, when and why (step, time, cloud, quantity label, value; with
    ``clouds`` the cloud's district and x; ``method`` if given)."""
    code = Code(int(status.code))
    rep = {"code": code, "name": code.text}
    if code != Code.OK:
        q, cloud = int(status.quantity), int(status.cloud)
        rep.update(step=int(status.step), time=float(status.time), cloud=cloud,
                   quantity=Quantity(q).label if q >= 0 else None, value=float(status.value))
        if clouds is not None and cloud >= 0:
            rep["district"] = int(clouds.district[cloud])
            x = np.asarray(clouds.x[cloud], np.float64)
            rep["x"] = float(x) if x.ndim == 0 else x.tolist()
        if method:
            rep["method"] = method
    return rep


def step_limit_report(limit: int, t: float, steps: int, method: str = "") -> dict:
    """The report of a run that reached ``limit`` steps at time ``t`` before its t_end."""
    rep = {"code": Code.STEP_LIMIT, "name": f"step limit {limit} reached at t = {t:.6g} < t_end",
           "step": steps, "time": t, "cloud": -1, "quantity": Quantity.DT.label, "value": 0.0}
    if method:
        rep["method"] = method
    return rep


def describe(rep: dict, *, digits: int = 6, method: bool = True) -> str:
    """One line of a :func:`report`: ``'ok'``, or where, when and why the run stopped (numbers
    to ``digits`` significant digits; the method first when the report has one and ``method``)."""
    if rep.get("code", Code.OK) == Code.OK:
        return "ok"
    g = lambda v: f"{v:.{digits}g}"
    who = f"{rep['method'].upper()} run " if method and rep.get("method") else ""
    s = f"{who}stopped at step {rep.get('step')} (t = {g(rep.get('time', math.nan))} s): {rep.get('name')}"
    cloud = rep.get("cloud")
    if cloud is not None and cloud >= 0:
        x = rep.get("x", 0.0)
        xs = g(x) if not isinstance(x, list) else "(" + ", ".join(g(c) for c in x) + ")"
        s += (f"; cloud {cloud} (district {rep.get('district')}, x = {xs} m), "
              f"{rep.get('quantity')} = {g(rep.get('value', math.nan))}")
    elif rep.get("quantity") and rep["code"] != Code.STEP_LIMIT:
        s += f"; {rep['quantity']} = {g(rep.get('value', math.nan))}"
    return s
