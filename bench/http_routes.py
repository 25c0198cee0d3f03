"""Benchmark: the HTTP service on loopback, against calling the core in the same process.

Starts ``cdpr-sag serve`` itself on 127.0.0.1 (a temporary embedded data dir, a bootstrap
token, the `paper` robot), then measures

1. single-pose IK (catenary, lp, decoupled): requests/s and p50/p99 latency with 16 concurrent
   keep-alive clients (a small asyncio HTTP/1.1 client, so the load generator costs little CPU
   on the same machine); the baseline is the same single-pose call of ``inverse_kinematics`` in
   this process;
2. one 100,000-pose decoupled/lp batch end to end: JSON request built, sent, solved, answered
   and parsed by the client; the baseline is the core call alone;
3. each route a client names a robot by, against ``/healthz`` of the same server (the same 16
   clients; each route's run paired with a ``/healthz`` run beside it, ``--ratio-rounds``
   pairs): single-pose IK with the robot by name (``paper``, as the README does), by
   ``name@revision`` and by id, and ``GET /robots/{id}`` (by id and by name); the median ratio
   of each route's rate to its paired ``/healthz`` rate is printed (``--only-ratios``: just
   this).

With ``--against DIR`` (another source tree of the project, e.g. ``git archive main`` unpacked),
a second service is started from that tree and the single-pose load is measured on both, in
alternating rounds (``--rounds``), so that a change can be compared with the code before it in
one run on the same machine load; the ratio of the medians is printed. With ``--asgi`` as well,
each round also drives each tree's app in a process of its own without any network (the ASGI
calls alone, one request at a time) and reports its CPU time per single-pose IK request: the
cost of the service's own code, far less sensitive to the machine's load than requests/s.

Run: ``.venv/bin/python bench/http_routes.py`` (or ``make bench``); ``--help`` for the knobs.
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import os
import platform
import secrets
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import orjson

from cdpr import presets
from cdpr.statics import inverse_kinematics

ROOT = Path(__file__).resolve().parents[1]
BOX_LOW, BOX_HIGH = np.array([-3.5, -3.5, 0.2]), np.array([3.5, 3.5, 3.0])


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{model}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
        f"{platform.system()} {platform.release()}"
    )


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class Service:
    """``cdpr-sag serve`` in a subprocess on loopback, stopped like Ctrl-C."""

    def __init__(self, *, workers: int, source: Path = ROOT) -> None:
        self.source = source
        self.port = free_port()
        self.token = "cdpr_" + secrets.token_urlsafe(32)
        self.data_dir = tempfile.TemporaryDirectory(prefix="cdpr-bench-")
        env = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
        env.update(CDPR_DATA_DIR=self.data_dir.name, CDPR_BOOTSTRAP_TOKEN=self.token)
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cdpr_cli",
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--workers",
                str(workers),
                "--log-level",
                "warning",
            ],
            # `python -m` puts the working directory first on the path: serve that tree's code.
            cwd=source,
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        self.base = f"http://127.0.0.1:{self.port}"
        self.headers = {"Authorization": f"Bearer {self.token}"}

    def wait_ready(self, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"serve exited with {self.process.returncode}")
            try:
                if httpx.get(f"{self.base}/readyz", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise TimeoutError("the service did not become ready")

    def stop(self) -> None:
        try:
            os.killpg(self.process.pid, signal.SIGINT)
            self.process.wait(30)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(self.process.pid, signal.SIGKILL)
        self.data_dir.cleanup()


def get_bytes(path: str, token: str | None) -> bytes:
    auth = "" if token is None else f"Authorization: Bearer {token}\r\n"
    return f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n{auth}\r\n".encode()


def request_bytes(path: str, body: bytes, token: str) -> bytes:
    head = (
        f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {token}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    return head.encode() + body


async def read_response(reader: asyncio.StreamReader) -> tuple[int, bytes]:
    head = await reader.readuntil(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    length = 0
    for line in lines[1:]:
        name, _, value = line.partition(":")
        if name.lower() == "content-length":
            length = int(value)
    return status, await reader.readexactly(length)


async def one_client(
    port: int,
    requests: list[bytes],
    stop_at: float,
    measure_from: float,
    latencies: list[float],
    errors: list[int],
    counts: list[int],
) -> None:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    index = 0
    measured = 0
    try:
        while True:
            started = time.perf_counter()
            if started >= stop_at:
                break
            writer.write(requests[index % len(requests)])
            index += 1
            status, _ = await read_response(reader)
            finished = time.perf_counter()
            if started >= measure_from:
                measured += 1
                latencies.append(finished - started)
                if status != 200:
                    errors.append(status)
    finally:
        counts.append(measured)
        writer.close()


async def load(
    port: int, requests: list[bytes], *, clients: int, warmup: float, duration: float
) -> tuple[list[float], list[int], list[int]]:
    latencies: list[float] = []
    errors: list[int] = []
    counts: list[int] = []
    start = time.perf_counter()
    measure_from, stop_at = start + warmup, start + warmup + duration
    await asyncio.gather(
        *(
            one_client(port, requests, stop_at, measure_from, latencies, errors, counts)
            for _ in range(clients)
        )
    )
    return latencies, errors, counts


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def single_pose_baseline(poses: np.ndarray, seconds: float = 3.0) -> float:
    robot = presets.paper()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        inverse_kinematics(
            robot,
            poses[count % len(poses)],
            cable_model="catenary",
            tension_method="lp",
            statics="decoupled",
        )
        count += 1
    return count / (time.perf_counter() - start)


def batch_end_to_end(
    service: Service, path: str, batch: np.ndarray, *, fields: list[str] | None, repeats: int
) -> dict[str, float]:
    """From building the JSON request to the last byte of the answer, then the client's parse."""
    wires, parses = [], []
    body = b""
    content = b""
    with httpx.Client(base_url=service.base, headers=service.headers, timeout=120) as client:
        for _ in range(repeats):
            started = time.perf_counter()
            request: dict[str, object] = {
                "poses": batch.tolist(),
                "cable_model": "catenary",
                "tension_method": "lp",
                "statics": "decoupled",
            }
            if fields is not None:
                request["fields"] = fields
            body = orjson.dumps(request)
            response = client.post(path, content=body, headers={"Content-Type": "application/json"})
            content = response.content
            received = time.perf_counter()
            gc.disable()  # millions of small lists: the cyclic collector would dominate
            try:
                answer = orjson.loads(content)
            finally:
                gc.enable()
            parsed = time.perf_counter()
            assert response.status_code == 200 and len(answer["status"]) == len(batch)
            del answer
            wires.append(received - started)
            parses.append(parsed - received)
    return {
        "wire": statistics.median(wires),
        "best": min(wires),
        "worst": max(wires),
        "parse": statistics.median(parses),
        "request_mb": len(body) / 1e6,
        "answer_mb": len(content) / 1e6,
    }


# Run with `python -c` in a source tree (so that tree's `service` is imported): builds the app on
# a temporary embedded database with the `paper` robot, then solves single poses through the
# ASGI app, one request at a time, and prints the CPU time of each as JSON.
ASGI_DRIVER = r"""
import asyncio, gc, json, secrets, sys, tempfile, time
import numpy as np
try:
    from service.kit.settings import Settings
except ImportError:  # the layout before service/kit/
    from service.settings import Settings
from service.app import create_app
from service.bootstrap import prepare
from service.db.engine import Database

count = int(sys.argv[1])
token = "cdpr_" + secrets.token_urlsafe(32)
directory = tempfile.TemporaryDirectory(prefix="cdpr-asgi-")
settings = Settings(data_dir=directory.name, bootstrap_token=token)
db = Database.from_settings(settings)
robot_id = prepare(settings, db).paper_robot_id
app = create_app(settings, database=db, enqueue=lambda job_id: None)
path = f"/api/v1/robots/{robot_id}/ik"
poses = np.random.default_rng(2026).uniform([-3.5, -3.5, 0.2], [3.5, 3.5, 3.0], (1000, 3))
bodies = [json.dumps({"poses": [pose.tolist()]}).encode() for pose in poses]


def scope(body):
    return {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1",
            "method": "POST", "scheme": "http", "path": path, "raw_path": path.encode(),
            "query_string": b"", "root_path": "", "client": ("127.0.0.1", 1),
            "server": ("127.0.0.1", 80), "state": {},
            "headers": [(b"host", b"bench"), (b"authorization", f"Bearer {token}".encode()),
                        (b"content-type", b"application/json"),
                        (b"content-length", str(len(body)).encode())]}


async def request(body):
    messages = [{"type": "http.request", "body": body, "more_body": False}]
    status = []

    async def receive():
        return messages.pop() if messages else {"type": "http.disconnect"}

    async def send(message):
        if message["type"] == "http.response.start":
            status.append(message["status"])

    await app(scope(body), receive, send)
    return status[0]


async def main():
    started = asyncio.Event()
    lifespan = [{"type": "lifespan.startup"}]

    async def receive():
        if lifespan:
            return lifespan.pop()
        await asyncio.Event().wait()

    async def send(message):
        if message["type"] == "lifespan.startup.complete":
            started.set()

    asyncio.get_running_loop().create_task(
        app({"type": "lifespan", "asgi": {"version": "3.0"}, "state": {}}, receive, send))
    await started.wait()
    for index in range(500):  # warm-up: caches, the principal, the robot
        assert await request(bodies[index % len(bodies)]) == 200
    costs = []
    for index in range(count):
        before = time.process_time()
        status = await request(bodies[index % len(bodies)])
        costs.append(time.process_time() - before)
        assert status == 200, status
    print(json.dumps({"median_us": 1e6 * float(np.median(costs)),
                      "mean_us": 1e6 * float(np.mean(costs)),
                      "p99_us": 1e6 * float(np.percentile(costs, 99))}))


asyncio.run(main())
"""


def asgi_cost(source: Path, requests: int) -> dict[str, float]:
    """CPU time per single-pose IK request of the app of ``source``, driven in-process."""
    completed = subprocess.run(
        [sys.executable, "-c", ASGI_DRIVER, str(requests)],
        cwd=source,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    if completed.returncode != 0:
        raise RuntimeError(f"the ASGI driver failed in {source}:\n{completed.stderr}")
    result: dict[str, float] = orjson.loads(completed.stdout.strip().splitlines()[-1])
    return result


def single_pose_load(
    service: Service, poses: np.ndarray, args: argparse.Namespace
) -> tuple[float, list[float], list[int], list[int]]:
    """(requests/s, latencies, non-200 statuses, requests per connection) of the IK load."""
    robot = httpx.get(
        f"{service.base}/api/v1/robots/paper", headers=service.headers, timeout=10
    ).json()
    path = f"/api/v1/robots/{robot['id']}/ik"
    requests = [
        request_bytes(path, orjson.dumps({"poses": [pose.tolist()]}), service.token)
        for pose in poses
    ]
    latencies, errors, counts = asyncio.run(
        load(
            service.port, requests, clients=args.clients, warmup=args.warmup, duration=args.duration
        )
    )
    return len(latencies) / args.duration, latencies, errors, counts


def route_targets(service: Service, poses: np.ndarray) -> dict[str, list[bytes]]:
    """The requests of each measured route (``healthz`` first: the baseline)."""
    robot = httpx.get(
        f"{service.base}/api/v1/robots/paper", headers=service.headers, timeout=10
    ).json()
    bodies = [orjson.dumps({"poses": [pose.tolist()]}) for pose in poses]

    def ik(reference: str) -> list[bytes]:
        path = f"/api/v1/robots/{reference}/ik"
        return [request_bytes(path, body, service.token) for body in bodies]

    return {
        "healthz": [get_bytes("/healthz", None)],
        "ik by name": ik(robot["name"]),
        "ik by name@revision": ik(f"{robot['name']}@{robot['revision']}"),
        "ik by id": ik(robot["id"]),
        "GET robot by id": [get_bytes(f"/api/v1/robots/{robot['id']}", service.token)],
        "GET robot by name": [get_bytes(f"/api/v1/robots/{robot['name']}", service.token)],
    }


def route_ratios(service: Service, poses: np.ndarray, args: argparse.Namespace) -> None:
    """Each route's rate over the ``/healthz`` rate of the same server and round."""
    targets = route_targets(service, poses)
    # Warm every API process up first (new connections spread over them): caches, and a
    # core compiled at its first call must not fall into a measured window.
    for _ in range(8):
        response = httpx.post(
            f"{service.base}/api/v1/robots/paper/ik",
            json={"poses": [[0.5, 0.2, 1.0]]},
            headers=service.headers,
            timeout=300,
        )
        assert response.status_code == 200, response.text
    rates: dict[str, list[float]] = {name: [] for name in targets}
    ratios: dict[str, list[float]] = {name: [] for name in targets if name != "healthz"}

    def measure(name: str) -> tuple[float, list[float], list[int]]:
        latencies, errors, _ = asyncio.run(
            load(
                service.port,
                targets[name],
                clients=args.clients,
                warmup=0.5,
                duration=args.ratio_duration,
            )
        )
        rate = len(latencies) / args.ratio_duration
        rates[name].append(rate)
        return rate, latencies, errors

    # Each route is measured right beside a /healthz run of its own (the order alternating by
    # round), so that the machine's load drifts as little as possible within a pair.
    for round_index in range(args.ratio_rounds):
        for name in ratios:
            pair = ["healthz", name] if round_index % 2 == 0 else [name, "healthz"]
            measured = {label: measure(label) for label in pair}
            healthz = measured["healthz"][0]
            rate, latencies, errors = measured[name]
            ratios[name].append(rate / healthz)
            print(
                f"round {round_index + 1} {name:20} {rate:7,.0f} req/s = "
                f"{rate / healthz:.2f} x healthz ({healthz:,.0f} req/s), "
                f"p50 {1e3 * percentile(latencies, 50):.2f} ms, "
                f"p99 {1e3 * percentile(latencies, 99):.2f} ms, "
                f"non-200: {len(errors) + len(measured['healthz'][2])}"
            )
    print(
        f"median of {args.ratio_rounds} rounds ({args.clients} keep-alive clients, "
        f"{args.workers} API processes, {args.ratio_duration:g} s a run): healthz "
        f"{statistics.median(rates['healthz']):,.0f} req/s"
    )
    for name, values in ratios.items():
        print(
            f"  {name:20} {statistics.median(rates[name]):7,.0f} req/s, "
            f"ratio to healthz {statistics.median(values):.2f} "
            f"(rounds: {', '.join(f'{v:.2f}' for v in values)})"
        )


def compare(poses: np.ndarray, args: argparse.Namespace) -> None:
    """The single-pose load on this tree and on ``--against``, in alternating rounds."""
    services = {
        "this tree": Service(workers=args.workers),
        "against": Service(workers=args.workers, source=Path(args.against).resolve()),
    }
    rates: dict[str, list[float]] = {name: [] for name in services}
    p99s: dict[str, list[float]] = {name: [] for name in services}
    cpu: dict[str, list[float]] = {name: [] for name in services}
    try:
        for service in services.values():
            service.wait_ready()
        for round_index in range(args.rounds):
            # Alternate which goes first, so that a drift of the machine's load hits both alike.
            order = list(services.items())
            if round_index % 2:
                order.reverse()
            for name, service in order:
                rate, latencies, errors, _ = single_pose_load(service, poses, args)
                rates[name].append(rate)
                p99s[name].append(1e3 * percentile(latencies, 99))
                print(
                    f"round {round_index + 1} {name:9} ({service.source}): {rate:,.0f} req/s, "
                    f"p50 {1e3 * percentile(latencies, 50):.2f} ms, p99 {p99s[name][-1]:.2f} "
                    f"ms, non-200: {len(errors)}"
                )
                if args.asgi:
                    cost = asgi_cost(service.source, args.asgi)
                    cpu[name].append(cost["median_us"])
                    print(
                        f"round {round_index + 1} {name:9} in-process ASGI: CPU per request "
                        f"median {cost['median_us']:.1f} µs, mean {cost['mean_us']:.1f} µs, "
                        f"p99 {cost['p99_us']:.1f} µs"
                    )
    finally:
        for service in services.values():
            service.stop()
    ours, theirs = statistics.median(rates["this tree"]), statistics.median(rates["against"])
    print(
        f"median of {args.rounds} rounds: this tree {ours:,.0f} req/s, p99 "
        f"{statistics.median(p99s['this tree']):.2f} ms; against {theirs:,.0f} req/s, p99 "
        f"{statistics.median(p99s['against']):.2f} ms; ratio this/against {ours / theirs:.3f}"
    )
    if args.asgi:
        ours_cpu, theirs_cpu = (
            statistics.median(cpu["this tree"]),
            statistics.median(cpu["against"]),
        )
        print(
            f"in-process CPU per single-pose request, median of {args.rounds} rounds: this "
            f"tree {ours_cpu:.1f} µs, against {theirs_cpu:.1f} µs; ratio this/against "
            f"{ours_cpu / theirs_cpu:.3f}"
        )
    print("load average after (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2, help="API processes of serve")
    parser.add_argument("--duration", type=float, default=10.0, help="measured seconds")
    parser.add_argument("--warmup", type=float, default=2.0)
    parser.add_argument("--batch", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3, help="runs of the batch")
    parser.add_argument(
        "--against",
        metavar="DIR",
        help="another source tree: compare the single-pose load of both, in alternating rounds",
    )
    parser.add_argument("--rounds", type=int, default=4, help="rounds with --against")
    parser.add_argument(
        "--asgi",
        type=int,
        default=0,
        metavar="N",
        help="with --against: also N in-process ASGI requests per tree and round (CPU per request)",
    )
    parser.add_argument(
        "--ratio-rounds", type=int, default=5, help="rounds of the routes against /healthz"
    )
    parser.add_argument(
        "--ratio-duration", type=float, default=2.0, help="measured seconds per route and round"
    )
    parser.add_argument(
        "--only-ratios", action="store_true", help="only the routes against /healthz"
    )
    args = parser.parse_args()

    rng = np.random.default_rng(2026)
    poses = rng.uniform(BOX_LOW, BOX_HIGH, size=(1000, 3))
    print(f"machine: {machine()}")
    print("load average before (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    if args.against is not None:
        compare(poses, args)
        return
    service = Service(workers=args.workers)
    try:
        service.wait_ready()
        route_ratios(service, poses, args)
        if args.only_ratios:
            print(
                "load average after (1, 5, 15 min): "
                + ", ".join(f"{v:.2f}" for v in os.getloadavg())
            )
            return
        rate, latencies, errors, counts = single_pose_load(service, poses, args)
        print(
            f"single-pose IK over HTTP ({args.clients} clients, {args.workers} API processes, "
            f"{args.duration:.0f} s): {rate:,.0f} req/s, "
            f"p50 {1e3 * percentile(latencies, 50):.2f} ms,"
            f" p90 {1e3 * percentile(latencies, 90):.2f} ms,"
            f" p99 {1e3 * percentile(latencies, 99):.2f} ms,"
            f" max {1e3 * max(latencies):.1f} ms, non-200: {len(errors)}; "
            f"requests per connection {min(counts)}..{max(counts)}"
        )
        robot = httpx.get(
            f"{service.base}/api/v1/robots/paper", headers=service.headers, timeout=10
        ).json()
        path = f"/api/v1/robots/{robot['id']}/ik"

        batch = rng.uniform(BOX_LOW, BOX_HIGH, size=(args.batch, 3))
        for label, fields in (("all columns", None), ("fields=[cable_length]", ["cable_length"])):
            run = batch_end_to_end(service, path, batch, fields=fields, repeats=args.repeats)
            print(
                f"{args.batch:,}-pose decoupled/lp batch, {label}: request to last byte "
                f"median {run['wire']:.3f} s (best {run['best']:.3f}, worst {run['worst']:.3f}); "
                f"client-side JSON "
                f"parse {run['parse']:.3f} s more; request {run['request_mb']:.1f} MB, "
                f"answer {run['answer_mb']:.1f} MB"
            )
    finally:
        service.stop()
    print("load average after (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    baseline = single_pose_baseline(poses)
    computes = []
    robot_core = presets.paper()
    for _ in range(args.repeats):
        started = time.perf_counter()
        inverse_kinematics(
            robot_core, batch, cable_model="catenary", tension_method="lp", statics="decoupled"
        )
        computes.append(time.perf_counter() - started)
    print(
        f"baseline, same process: single-pose inverse_kinematics {baseline:,.0f} calls/s "
        f"on one core; {args.batch:,}-pose call {statistics.median(computes):.3f} s (median)"
    )


if __name__ == "__main__":
    main()
