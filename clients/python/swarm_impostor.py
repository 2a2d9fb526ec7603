#!/usr/bin/env python3
"""A test tool for the world's binding of agent ids to publishers (docs/wire.md, "Who may
speak for an agent"): a second process that claims an agent it does not own.

    python3 clients/python/swarm_impostor.py --run-id ID --agent 3 --from-tick 20

It follows the world's clock and, from --from-tick on, publishes one valid command for
--agent per tick it sees (u = --u) and wakes the world. The world must refuse every one
with the rejected_command reason "agent 3 is bound to another publisher"; the run's
trajectory stays the one the real agent steers. Prints `sent N` on stdout at the end.
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import iceoryx2 as iox2  # noqa: E402

import swarm_wire as wire  # noqa: E402
from swarm_agent import retry  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(prog="swarm_impostor.py", description=__doc__.split("\n")[0])
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--agent", type=int, required=True, help="the agent id to claim")
    ap.add_argument("--from-tick", type=int, default=1, help="first tick to claim")
    ap.add_argument("--u", type=float, nargs=3, default=[3.0, -3.0, 0.0],
                    help="the command to send (valid, so only the binding can refuse it)")
    ap.add_argument("--start-timeout", type=float, default=60.0)
    ap.add_argument("--ready", metavar="FILE", help="create FILE once the ports exist")
    a = ap.parse_args()
    wire.check_run_id(a.run_id)
    iox2.set_log_level(iox2.LogLevel.Error)
    names = wire.ServiceNames(a.run_id)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("impostor"))
        .config(wire.run_config(a.run_id))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )

    def svc(name):
        return node.service_builder(iox2.ServiceName.new(name))

    t = a.start_timeout
    commands = retry("opening commands", t,
                     lambda: svc(names.commands()).publish_subscribe(wire.Command).open())
    clock_service = retry("opening clock", t,
                          lambda: svc(names.clock()).publish_subscribe(wire.Clock).open())
    world_wake = retry("opening world wake", t, lambda: svc(names.world_wake_external()).event().open())
    publisher = commands.publisher_builder().create()
    clock = clock_service.subscriber_builder().create()
    notifier = world_wake.notifier_builder().create()
    if a.ready:
        open(a.ready, "w").close()
    sent = 0
    last = None
    seen_clock = False
    started = time.monotonic()
    while True:
        newest = None
        stop = False
        while (s := clock.receive()) is not None:
            c = s.payload().contents
            newest, stop = c.tick, stop or c.stop != 0
            seen_clock = True
            s.delete()
        if stop:
            break
        if newest is not None and newest >= a.from_tick and newest != last:
            cmd = wire.Command()
            cmd.tick = newest
            cmd.agent = a.agent
            cmd.u[:] = a.u
            cmd.sent_ns = time.monotonic_ns()
            publisher.send_copy(cmd)
            notifier.notify()
            sent += 1
            last = newest
        if not seen_clock and time.monotonic() - started > t:
            print(f"no clock within {t} s", file=sys.stderr)
            return 1
        time.sleep(0.0005)
    for p in (publisher, clock, notifier):
        p.delete()
    print(f"sent {sent}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
