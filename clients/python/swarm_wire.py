"""The swarm's wire contract in Python: ctypes mirrors of the Rust `#[repr(C)]` types,
the service names of a run and its iceoryx2 config (docs/wire.md is the reference).

iceoryx2 connects a Python port to a Rust one only when the type name, size and
alignment of every payload and user header agree; `type_name()` returns the Rust
`#[type_name]`, and `check_layouts()` asserts the sizes and offsets of docs/wire.md.
"""

import ctypes

import iceoryx2 as iox2

F64x3 = ctypes.c_double * 3

#: Every iceoryx2 file of run <ID> starts with this prefix + "<ID>_".
SWARM_PREFIX = "iox2_swarm_"

#: Where the swarm's iceoryx2 keeps its static files (transport/src/node.rs ROOT_PATH).
ROOT_PATH = "/dev/shm/iceoryx2/"


class Reference(ctypes.Structure):
    """Navigator -> world: x_r, v_r, f_r of `tick` (also inside every perception)."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("x", F64x3),
        ("v", F64x3),
        ("f", F64x3),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.Reference.v1"


class PerceptionHeader(ctypes.Structure):
    """World -> agent i: the user header of a perception sample."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("agent", ctypes.c_uint32),
        ("neighbours", ctypes.c_uint32),
        ("x", F64x3),
        ("v", F64x3),
        ("reference", Reference),
        ("published_ns", ctypes.c_uint64),
        ("tick_start_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.PerceptionHeader.v2"


class NeighbourSample(ctypes.Structure):
    """One element of a perception's payload slice: a neighbour within R, relative."""

    _fields_ = [
        ("id", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("rel_x", F64x3),
        ("rel_v", F64x3),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.NeighbourSample.v1"


class Command(ctypes.Structure):
    """Agent -> world: the command u computed from the perception of `tick`."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("agent", ctypes.c_uint32),
        ("active", ctypes.c_uint16),
        ("infeasible", ctypes.c_uint16),
        ("u", F64x3),
        ("correction", ctypes.c_double),
        ("perception_published_ns", ctypes.c_uint64),
        ("received_ns", ctypes.c_uint64),
        ("sent_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.Command.v2"


class Clock(ctypes.Structure):
    """World -> everyone: the tick the world has started; stop != 0 ends the run."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("last_tick", ctypes.c_uint64),
        ("stop", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.Clock.v1"


#: (type, size, alignment, {field: offset}) as docs/wire.md tabulates them.
LAYOUTS = [
    (Reference, 80, 8, {"tick": 0, "x": 8, "v": 32, "f": 56}),
    (
        PerceptionHeader,
        160,
        8,
        {
            "tick": 0,
            "agent": 8,
            "neighbours": 12,
            "x": 16,
            "v": 40,
            "reference": 64,
            "published_ns": 144,
            "tick_start_ns": 152,
        },
    ),
    (NeighbourSample, 56, 8, {"id": 0, "_reserved": 4, "rel_x": 8, "rel_v": 32}),
    (
        Command,
        72,
        8,
        {
            "tick": 0,
            "agent": 8,
            "active": 12,
            "infeasible": 14,
            "u": 16,
            "correction": 40,
            "perception_published_ns": 48,
            "received_ns": 56,
            "sent_ns": 64,
        },
    ),
    (Clock, 24, 8, {"tick": 0, "last_tick": 8, "stop": 16, "_reserved": 20}),
]


def check_layouts() -> None:
    """Raise if a structure's size, alignment or a field offset differs from the contract."""
    for t, size, align, offsets in LAYOUTS:
        if ctypes.sizeof(t) != size or ctypes.alignment(t) != align:
            raise AssertionError(
                f"{t.__name__}: size {ctypes.sizeof(t)} align {ctypes.alignment(t)}, "
                f"the contract says {size} and {align}"
            )
        for name, off in offsets.items():
            got = getattr(t, name).offset
            if got != off:
                raise AssertionError(f"{t.__name__}.{name} at {got}, contract says {off}")


class ServiceNames:
    """The names of run `run_id`'s services (contract/src/names.rs)."""

    def __init__(self, run_id: str) -> None:
        self.prefix = f"swarm/{run_id}"

    def perception(self, agent: int) -> str:
        return f"{self.prefix}/agent/{agent}/perception"

    def agent_wake(self, agent: int) -> str:
        return f"{self.prefix}/agent/{agent}/wake"

    def commands(self) -> str:
        return f"{self.prefix}/commands"

    def world_wake_external(self) -> str:
        # An external agent's "a command arrived" (the world's own world/wake is of the
        # runtime's service type, which iceoryx2's bindings cannot open; docs/wire.md).
        return f"{self.prefix}/world/wake-external"

    def reference(self) -> str:
        return f"{self.prefix}/reference"

    def clock(self) -> str:
        return f"{self.prefix}/clock"

    def navigator_wake(self) -> str:
        return f"{self.prefix}/navigator/wake"


def check_run_id(run_id: str) -> None:
    """A run id is 1-40 characters of a-z, 0-9 and '-' (transport/src/node.rs)."""
    ok = 0 < len(run_id) <= 40 and all(c.isdigit() or c == "-" or "a" <= c <= "z" for c in run_id)
    if not ok:
        raise ValueError(f"run id `{run_id}` must be 1-40 characters of a-z, 0-9 and -")


def run_config(run_id: str) -> "iox2.config.Config":
    """The iceoryx2 config of run `run_id`: the 0.10 defaults with the run's file prefix
    and the swarm's root path."""
    check_run_id(run_id)
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(f"{SWARM_PREFIX}{run_id}_")
    cfg.global_cfg.root_path = iox2.Path.new(ROOT_PATH)
    return cfg
