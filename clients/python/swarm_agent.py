#!/usr/bin/env python3
"""One agent of a swarm run, in Python: the wire contract of docs/wire.md over the
iceoryx2 Python bindings and the control law of swarm_control.py.

    python3 clients/python/swarm_agent.py --run-id ID --id 3 --scenario RUN/scenario.toml

It waits for its perception (which carries the tick's reference), computes u_i, publishes
one Command and wakes the world; it ends when the world's clock says stop. --run-id and
--scenario default to $SWARM_RUN_ID and $SWARM_SCENARIO. Exit codes as swarm-agent's:
0 the world ended the run; 1 error; 2 bad arguments; 130 SIGINT/SIGTERM.
"""

import argparse
import ctypes
import gc
import json
import os
import signal
import sys
import time
import tomllib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import iceoryx2 as iox2  # noqa: E402

import swarm_control  # noqa: E402
import swarm_wire as wire  # noqa: E402

_stop_signal = None


def _on_signal(sig, _frame):
    global _stop_signal
    _stop_signal = sig


def log(agent: int, msg: str) -> None:
    print(f"swarm_agent.py {agent}: {msg}", file=sys.stderr, flush=True)


def parse_args(argv):
    ap = argparse.ArgumentParser(
        prog="swarm_agent.py",
        description="One agent of a swarm run (docs/wire.md), written in Python.",
    )
    ap.add_argument("--run-id", default=os.environ.get("SWARM_RUN_ID"),
                    help="the run id (default: $SWARM_RUN_ID)")
    ap.add_argument("--id", type=int, required=True, help="this agent's id, 0..n-1")
    ap.add_argument("--scenario", default=os.environ.get("SWARM_SCENARIO"),
                    help="the run's resolved scenario.toml (default: $SWARM_SCENARIO)")
    ap.add_argument("--start-timeout", type=float, default=60.0,
                    help="seconds to wait for the world's services (default 60)")
    ap.add_argument("--stats", metavar="FILE",
                    help="write per-tick timing statistics as JSON to FILE at the end")
    a = ap.parse_args(argv)
    if not a.run_id:
        ap.error("--run-id (or $SWARM_RUN_ID) is required")
    if not a.scenario:
        ap.error("--scenario (or $SWARM_SCENARIO) is required: the run folder's scenario.toml")
    try:
        wire.check_run_id(a.run_id)
    except ValueError as e:
        ap.error(str(e))
    if not a.start_timeout > 0:
        ap.error("--start-timeout must be > 0")
    return a


def retry(what: str, timeout: float, f):
    """Call f until it succeeds (the world creates the services) or `timeout` passes."""
    start = time.monotonic()
    pause = 0.002
    while True:
        try:
            return f()
        except Exception as e:  # iceoryx2 raises its own *OpenError types
            if time.monotonic() - start > timeout:
                raise RuntimeError(
                    f"{what}: gave up after {timeout:.1f} s (is the world running with "
                    f"the same run id?): {e!r}"
                ) from e
            if _stop_signal is not None:
                raise RuntimeError(f"{what}: stopped by a signal") from e
            time.sleep(pause)
            pause = min(pause * 2, 0.1)


class Ports:
    """The agent's iceoryx2 node and ports (docs/wire.md, "Services")."""

    def __init__(self, run_id: str, agent: int, timeout: float) -> None:
        names = wire.ServiceNames(run_id)
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"py-agent-{agent}"))
            .config(wire.run_config(run_id))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )

        def svc(name):
            return self.node.service_builder(iox2.ServiceName.new(name))

        perception = retry("opening perception", timeout, lambda: (
            svc(names.perception(agent))
            .publish_subscribe(iox2.Slice[wire.NeighbourSample])
            .user_header(wire.PerceptionHeader)
            .open()))
        wake = retry("opening wake event", timeout,
                     lambda: svc(names.agent_wake(agent)).event().open())
        commands = retry("opening commands", timeout,
                         lambda: svc(names.commands()).publish_subscribe(wire.Command).open())
        world_wake = retry("opening world wake event", timeout,
                           lambda: svc(names.world_wake_external()).event().open())
        self.clock_service = retry(
            "opening clock", timeout,
            lambda: svc(names.clock()).publish_subscribe(wire.Clock).open())
        self.perception = perception.subscriber_builder().create()
        self.listener = wake.listener_builder().create()
        self.publisher = commands.publisher_builder().create()
        self.world_wake = world_wake.notifier_builder().create()
        self.clock = self.clock_service.subscriber_builder().create()
        self._services = [perception, wake, commands, world_wake]

    def world_alive(self) -> bool:
        return self.clock_service.dynamic_config.number_of_publishers > 0

    def close(self) -> None:
        """Release the ports now (the node goes with the last reference to it)."""
        for p in (self.perception, self.listener, self.publisher, self.world_wake, self.clock):
            p.delete()
        self._services.clear()
        self.clock_service = None
        self.node = None


class Timing:
    """Per-tick compute time (perception held -> command sent), in microseconds."""

    def __init__(self) -> None:
        self.compute_us = []

    def summary(self) -> dict:
        if not self.compute_us:
            return {"ticks": 0}
        a = np.array(self.compute_us)
        return {
            "ticks": int(a.size),
            "compute_us_mean": float(a.mean()),
            "compute_us_p50": float(np.percentile(a, 50)),
            "compute_us_p99": float(np.percentile(a, 99)),
            "compute_us_max": float(a.max()),
        }


def newest_perception(ports: Ports, agent: int, last_tick):
    """Drain the subscriber; the newest perception for this agent after `last_tick`."""
    newest = None
    while True:
        sample = ports.perception.receive()
        if sample is None:
            return newest
        h = wire.PerceptionHeader()
        ctypes.memmove(ctypes.byref(h), sample.user_header_ptr, ctypes.sizeof(h))
        if h.agent != agent:
            log(agent, f"perception for agent {h.agent} (tick {h.tick}) rejected")
        elif last_tick is not None and h.tick <= last_tick:
            log(agent, f"stale perception of tick {h.tick} rejected (last {last_tick})")
        else:
            n = sample.header.number_of_elements
            raw = ctypes.string_at(sample.payload_ptr, n * ctypes.sizeof(wire.NeighbourSample))
            newest = (h, np.frombuffer(raw, dtype=swarm_control.NEIGHBOUR_DTYPE),
                      time.monotonic_ns())
        sample.delete()


def stop_requested(ports: Ports) -> bool:
    stop = False
    while True:
        sample = ports.clock.receive()
        if sample is None:
            return stop
        if sample.payload().contents.stop != 0:
            stop = True
        sample.delete()


def run(a) -> int:
    with open(a.scenario, "rb") as f:
        sc = swarm_control.scenario_from_toml(tomllib.load(f))
    if not 0 <= a.id < sc.n:
        log(a.id, f"--id {a.id} is out of range: the scenario has {sc.n} agents")
        return 2
    wire.check_layouts()
    iox2.set_log_level(iox2.LogLevel.Error)
    ports = Ports(a.run_id, a.id, a.start_timeout)
    log(a.id, f"connected to run {a.run_id} ({sc.name}, {sc.n} agents)")
    timing = Timing()
    # Everything allocated so far (modules, the ports, the scenario) lives as long as the
    # process: moved out of the collector's reach, a collection in the tick loop has only
    # the loop's own short-lived objects to scan.
    gc.collect()
    gc.freeze()
    last_tick = None
    idle_since = time.monotonic()
    code = 0
    try:
        while True:
            if _stop_signal is not None:
                code = 130
                break
            stop = stop_requested(ports)
            got = newest_perception(ports, a.id, last_tick)
            if stop:
                break
            if got is None:
                try:
                    ports.listener.timed_wait(iox2.Duration.from_millis(100))
                except Exception as e:  # an interrupted wait: the loop checks the signal
                    if _stop_signal is None:
                        raise RuntimeError(f"waiting for the wake event: {e!r}") from e
                if time.monotonic() - idle_since > 1.0:
                    if not ports.world_alive():
                        raise RuntimeError("the world is gone (no clock publisher)")
                    idle_since = time.monotonic()
                continue
            h, nb, received = got
            r = h.reference
            u = swarm_control.control(
                a.id,
                np.array(h.x[:]),
                np.array(h.v[:]),
                nb["id"],
                nb["rel_x"],
                nb["rel_v"],
                sc.offsets,
                np.array(r.x[:]),
                np.array(r.v[:]),
                np.array(r.f[:]),
                sc.params,
            )
            cmd = wire.Command()
            cmd.tick = h.tick
            cmd.agent = a.id
            cmd.u[:] = [float(c) for c in u]
            cmd.perception_published_ns = h.published_ns
            cmd.received_ns = received
            cmd.sent_ns = time.monotonic_ns()
            ports.publisher.send_copy(cmd)
            ports.world_wake.notify()
            timing.compute_us.append((cmd.sent_ns - received) / 1000.0)
            last_tick = h.tick
            idle_since = time.monotonic()
    finally:
        ports.close()
        s = timing.summary()
        if s["ticks"]:
            log(a.id, "{} commands; compute us mean {:.1f} p50 {:.1f} p99 {:.1f} max {:.1f}".format(
                s["ticks"], s["compute_us_mean"], s["compute_us_p50"], s["compute_us_p99"],
                s["compute_us_max"]))
        if a.stats:
            with open(a.stats, "w") as f:
                json.dump(s, f, indent=2)
    return code


def main(argv=None) -> int:
    a = parse_args(sys.argv[1:] if argv is None else argv)
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    try:
        return run(a)
    except Exception as e:
        if _stop_signal is not None:
            log(a.id, f"stopped by signal {_stop_signal}")
            return 130
        log(a.id, f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
