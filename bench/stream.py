"""Benchmark: the IK stream (``WS /api/v1/robots/{robot_id}/stream``) at a control loop's rate.

Starts ``cdpr-sag serve`` on 127.0.0.1 (bench/http_routes.py's ``Service``: a temporary embedded
data dir, a bootstrap token, the `paper` robot), opens one stream to ``paper`` and sends single-pose
``ik`` messages at a fixed rate (``--rate``, default 1,000 a second, open loop: message i leaves
at start + i / rate whether or not the answers keep up) for ``--duration`` seconds, reading the
answers on another task. Reports messages sent, answered and lost (none may be), answers that
are problems or name the wrong number of poses, and the round trip (send to answer) p50, p90,
p99 and max.

Baselines in the same run: the same single-pose load as sequential ``POST …/ik`` requests on one
keep-alive connection (round trip p50/p99; the ratio stream/HTTP), and the single-pose
``inverse_kinematics`` call in this process (its median time: the floor of any round trip).

Run: ``.venv/bin/python bench/stream.py`` (``--help`` for the knobs).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time

import http_routes as bench_http  # bench/http_routes.py: the served process
import numpy as np
import orjson
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from cdpr import presets
from cdpr.statics import inverse_kinematics


def percentiles(values: list[float]) -> str:
    array = 1e3 * np.asarray(values)
    p50, p90, p99 = np.percentile(array, [50, 90, 99])
    return f"p50 {p50:.3f} ms, p90 {p90:.3f} ms, p99 {p99:.3f} ms, max {array.max():.2f} ms"


async def stream_load(
    service: object, reference: str, bodies: list[bytes], *, rate: float, duration: float
) -> dict[str, object]:
    url = f"ws://127.0.0.1:{service.port}/api/v1/robots/{reference}/stream"  # type: ignore[attr-defined]
    headers = {"Authorization": f"Bearer {service.token}"}  # type: ignore[attr-defined]
    total = int(rate * duration)
    sent_at: list[float] = [0.0] * total
    round_trips: list[float] = []
    bad: list[str] = []
    closed: list[str] = []
    # No compression (it costs both ends CPU on messages of a few hundred bytes); no client
    # pings (a pong queued behind a backlog would end the run instead of measuring it).
    async with connect(
        url, additional_headers=headers, compression=None, max_size=None, ping_interval=None
    ) as ws:
        # Warm-up: the robot cache, the principal, the batcher's first call.
        for body in bodies[:200]:
            await ws.send(body.decode())
            await ws.recv()

        async def receive() -> None:
            for index in range(total):
                try:
                    answer = await ws.recv()
                except ConnectionClosed as error:
                    closed.append(repr(error))
                    return
                round_trips.append(time.perf_counter() - sent_at[index])
                parsed = orjson.loads(answer)
                if not isinstance(parsed.get("status"), list) or parsed.get("n_poses") != 1:
                    bad.append(str(answer)[:200])

        receiver = asyncio.create_task(receive())
        start = time.perf_counter()
        late = 0
        for index in range(total):
            due = start + index / rate
            delay = due - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            elif delay < -0.005:
                late += 1
            sent_at[index] = time.perf_counter()
            try:
                await ws.send(bodies[index % len(bodies)].decode())
            except ConnectionClosed:
                break
        sending = time.perf_counter() - start
        try:
            await asyncio.wait_for(receiver, timeout=30)
        except TimeoutError:
            receiver.cancel()
    return {
        "sent": total,
        "answered": len(round_trips),
        "bad": bad,
        "round_trips": round_trips,
        "send_seconds": sending,
        "late_sends": late,
        "closed": closed,
    }


async def stream_sequential(
    service: object, reference: str, bodies: list[bytes], count: int
) -> list[float]:
    """Round trips of ``count`` single-pose messages on one stream, each sent after the
    previous answer (the same closed loop as :func:`http_sequential`)."""
    url = f"ws://127.0.0.1:{service.port}/api/v1/robots/{reference}/stream"  # type: ignore[attr-defined]
    headers = {"Authorization": f"Bearer {service.token}"}  # type: ignore[attr-defined]
    times: list[float] = []
    async with connect(
        url, additional_headers=headers, compression=None, max_size=None, ping_interval=None
    ) as ws:
        for index in range(count + 200):
            started = time.perf_counter()
            await ws.send(bodies[index % len(bodies)].decode())
            await ws.recv()
            if index >= 200:
                times.append(time.perf_counter() - started)
    return times


async def http_sequential(
    service: object, reference: str, bodies: list[bytes], count: int
) -> list[float]:
    """Round trips of ``count`` sequential single-pose POST …/ik on one keep-alive connection."""
    port, token = service.port, service.token  # type: ignore[attr-defined]
    path = f"/api/v1/robots/{reference}/ik"
    requests = [bench_http.request_bytes(path, body, token) for body in bodies]
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    times: list[float] = []
    try:
        for index in range(count + 200):
            started = time.perf_counter()
            writer.write(requests[index % len(requests)])
            status, _ = await bench_http.read_response(reader)
            if index >= 200:
                times.append(time.perf_counter() - started)
            assert status == 200, status
    finally:
        writer.close()
    return times


def core_call_seconds(poses: np.ndarray, count: int = 2000) -> float:
    robot = presets.paper()
    times = []
    for index in range(count):
        started = time.perf_counter()
        inverse_kinematics(
            robot,
            poses[index % len(poses)],
            cable_model="catenary",
            tension_method="lp",
            statics="decoupled",
        )
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="messages a second")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds of sending")
    parser.add_argument("--reference", default="paper", help="the robot as the path names it")
    parser.add_argument("--http", type=int, default=5000, help="sequential POSTs of the baseline")
    args = parser.parse_args()

    rng = np.random.default_rng(2026)
    poses = rng.uniform(bench_http.BOX_LOW, bench_http.BOX_HIGH, size=(1000, 3))
    bodies = [orjson.dumps({"poses": [pose.tolist()]}) for pose in poses]
    print(f"machine: {bench_http.machine()}")
    print("load average before (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    service = bench_http.Service(workers=1)
    try:
        service.wait_ready()
        run = asyncio.run(
            stream_load(service, args.reference, bodies, rate=args.rate, duration=args.duration)
        )
        http = asyncio.run(http_sequential(service, args.reference, bodies, args.http))
        closed_loop = asyncio.run(stream_sequential(service, args.reference, bodies, args.http))
    finally:
        service.stop()
    round_trips: list[float] = run["round_trips"]  # type: ignore[assignment]
    bad: list[str] = run["bad"]  # type: ignore[assignment]
    lost = int(run["sent"]) - int(run["answered"])  # type: ignore[call-overload]
    print(
        f"stream to {args.reference!r}: {run['sent']:,} single-pose messages at "
        f"{args.rate:,.0f}/s for {args.duration:g} s (sent in {run['send_seconds']:.2f} s, "
        f"{run['late_sends']} sends over 5 ms late): answered {run['answered']:,}, lost {lost}, "
        f"bad answers {len(bad)}"
    )
    if bad:
        print(f"  first bad answer: {bad[0]}")
    if run["closed"]:
        print(f"  the stream was closed: {run['closed'][0]}")
    print(f"  round trip: {percentiles(round_trips)}")
    print(
        f"the same stream, closed loop ({args.http:,} messages, each sent after the previous "
        f"answer): {percentiles(closed_loop)}; closed-loop p50 / HTTP p50 "
        f"{np.median(closed_loop) / np.median(http):.2f}"
    )
    print(
        f"baseline, same server: {args.http:,} sequential POST …/ik on one keep-alive "
        f"connection: {percentiles(http)}; stream p50 / HTTP p50 "
        f"{np.median(round_trips) / np.median(http):.2f}"
    )
    print(
        f"baseline, this process: single-pose inverse_kinematics median "
        f"{1e3 * core_call_seconds(poses):.3f} ms"
    )
    print("load average after (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
