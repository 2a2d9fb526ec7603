"""The formation-tracking control law in NumPy: the same equations as shared/src/control.rs
and shared/src/potential.rs (bump eq. 7, adjacency eq. 8, action function eq. 11 with the
barrier policy, potential term eq. 14, formation term eq. 17, navigation term eq. 18), and
the same order of every floating-point operation, so a Python agent computes the commands
of the Rust agents bit for bit.

Order matters where results are summed: a 3-vector's norm is (x*x + y*y) + z*z, as
nalgebra's; the neighbour terms are accumulated one neighbour after another in ascending
id order (np.cumsum, never a pairwise np.sum); cosines are libm's (math.cos), as Rust's.
"""

import math
from dataclasses import dataclass

import numpy as np

#: A perception's neighbours as NumPy reads them from the wire (NeighbourSample, 56 bytes).
NEIGHBOUR_DTYPE = np.dtype(
    [("id", "<u4"), ("_reserved", "<u4"), ("rel_x", "<f8", (3,)), ("rel_v", "<f8", (3,))]
)


@dataclass(frozen=True)
class Params:
    """The control parameters of a scenario (names as in shared::potential::ControlParams)."""

    r_in: float = 3.0
    r_out: float = 5.0
    r_sense: float = 10.0
    k: float = 0.02
    h: float = 0.9
    k1: float = 1.0
    k2: float = 1.0
    potential: bool = True
    barrier: str = "clamp"
    contact_margin: float = 0.001

    @property
    def a(self) -> float:
        """r_in + r_out: the potential's minimum and the formation spacing (eq. 15)."""
        return self.r_in + self.r_out

    @property
    def c(self) -> float:
        """2 r_in: the contact distance."""
        return 2.0 * self.r_in


def bump(z: np.ndarray, h: float) -> np.ndarray:
    """Bump function zeta_h (eq. 7), element by element."""
    out = np.zeros_like(z)
    out[(z >= 0.0) & (z < h)] = 1.0
    for k in np.flatnonzero((z >= h) & (z <= 1.0)):
        out[k] = 0.5 * (1.0 + math.cos(math.pi * (float(z[k]) - h) / (1.0 - h)))
    return out


def adjacency(d: np.ndarray, p: Params) -> np.ndarray:
    """a_ij = zeta_h(d / R) (eq. 8)."""
    return bump(d / p.r_sense, p.h)


def _phi_raw(s: np.ndarray, p: Params) -> np.ndarray:
    """eq. 11 on (c, R], zero beyond R."""
    out = np.zeros_like(s)
    m = ~(s > p.r_sense)
    sm = s[m]
    out[m] = -p.k * (sm - p.a) * (sm - p.r_sense) / (sm - p.c)
    return out


def phi(s: np.ndarray, p: Params) -> np.ndarray:
    """Action function (eq. 11) with the barrier policy where d <= c."""
    if p.barrier == "clamp":
        return _phi_raw(np.maximum(s, p.c + p.contact_margin), p)
    if p.barrier == "paper":
        out = np.zeros_like(s)
        m = s > p.c
        out[m] = _phi_raw(s[m], p)
        return out
    raise ValueError(f"unknown barrier policy `{p.barrier}` (clamp or paper)")


def norms(rows: np.ndarray) -> np.ndarray:
    """|row| of each 3-vector, summed as nalgebra does: sqrt((x*x + y*y) + z*z)."""
    x, y, z = rows[:, 0], rows[:, 1], rows[:, 2]
    return np.sqrt(x * x + y * y + z * z)


def _sum_in_order(terms: np.ndarray) -> np.ndarray:
    """0 + t_0 + t_1 + ..., left to right (the Rust loop's `+=`)."""
    if len(terms) == 0:
        return np.zeros(3)
    return np.cumsum(np.vstack([np.zeros((1, 3)), terms]), axis=0)[-1]


def control_terms(
    i: int,
    x_i: np.ndarray,
    v_i: np.ndarray,
    ids: np.ndarray,
    rel_x: np.ndarray,
    rel_v: np.ndarray,
    offsets: np.ndarray,
    r_x: np.ndarray,
    r_v: np.ndarray,
    r_f: np.ndarray,
    p: Params,
):
    """(u_po, u_fo, u_tr) of agent i; the neighbours must be in ascending id order."""
    p_i = offsets[i]
    e_i = x_i - p_i
    u_po = np.zeros(3)
    u_fo = np.zeros(3)
    if len(ids) > 0:
        d = norms(rel_x)
        a = adjacency(d, p)
        used = a != 0.0
        d, a, ids_u, rx, rv = d[used], a[used], ids[used], rel_x[used], rel_v[used]
        if p.potential:
            # eq. 14: -a_ij phi(d) (x_i - x_j) / d, with x_i - x_j = -rel_x.
            m = d > 0.0
            w = a[m] * phi(d[m], p) / d[m]
            u_po = _sum_in_order(rx[m] * w[:, None])
        # eq. 17: e_i - e_j = -rel_x - p_i + p_j; u_fo -= de k1 a - rel_v k2 a.
        de = -rx - p_i + offsets[ids_u]
        t = de * (p.k1 * a)[:, None] - rv * (p.k2 * a)[:, None]
        u_fo = _sum_in_order(-t)
    # eq. 18
    u_tr = -(e_i - r_x) - (v_i - r_v) + r_f
    return u_po, u_fo, u_tr


def control(*args, **kwargs) -> np.ndarray:
    """u_i = u_po + u_fo + u_tr (eq. 10); arguments as control_terms."""
    u_po, u_fo, u_tr = control_terms(*args, **kwargs)
    return u_po + u_fo + u_tr


@dataclass(frozen=True)
class AgentScenario:
    """What an agent needs of a resolved scenario: the parameters and the offsets."""

    name: str
    dimensions: int
    params: Params
    offsets: np.ndarray
    dt: float

    @property
    def n(self) -> int:
        return len(self.offsets)


def scenario_from_toml(doc: dict) -> AgentScenario:
    """The agent's part of a resolved scenario (the run folder's scenario.toml)."""
    agent = doc.get("agent", {})
    ctl = doc.get("control", {})
    dims = int(doc.get("dimensions", 2))
    if dims not in (2, 3):
        raise ValueError(f"dimensions must be 2 or 3, not {dims}")
    rows = doc.get("formation", {}).get("offsets")
    if rows is None:
        raise ValueError(
            "formation.offsets missing: give a resolved scenario "
            "(the run folder's scenario.toml, or `swarm check SCENARIO --resolved`)"
        )
    offsets = np.zeros((len(rows), 3))
    for k, row in enumerate(rows):
        if len(row) != dims:
            raise ValueError(f"formation.offsets entry {k} has {len(row)} components, not {dims}")
        offsets[k, :dims] = row
    safety = str(ctl.get("safety", "none"))
    if safety != "none":
        raise ValueError(
            f'control.safety = "{safety}": the safety filter (docs/safety.md, '
            "shared/src/safety.rs) is not implemented here; this agent computes the "
            'control law of control.safety = "none" only'
        )
    p = Params(
        r_in=float(agent.get("body_radius", 3.0)),
        r_out=float(agent.get("avoidance_radius", 5.0)),
        r_sense=float(agent.get("sensing_radius", 10.0)),
        k=float(ctl.get("k", 0.02)),
        h=float(ctl.get("bump_h", 0.9)),
        k1=float(ctl.get("formation_gain", 1.0)),
        k2=float(ctl.get("damping_gain", 1.0)),
        potential=bool(ctl.get("potential", True)),
        barrier=str(ctl.get("barrier", "clamp")),
        contact_margin=float(ctl.get("contact_margin", 0.001)),
    )
    dt = float(doc.get("run", {}).get("dt", 0.01))
    return AgentScenario(str(doc.get("name", "")), dims, p, offsets, dt)
