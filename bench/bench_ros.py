"""
Benchmark of the ROS graph: /gqs latency, camera throughput, concurrent load (JSON).

Starts gqs_node, then (for the camera part) sim_node, from the built workspace
(``. ./env.sh``) on a private ROS domain and prints one JSON object:

- ``gqs_latency_ms``: p50/p99/mean round trip of /gqs for a cached object (the planned
  grasp of shape H, repeated ``--calls`` times; target p50 < 10 ms);
- ``camera``: /camera/image_raw messages delivered per second at ``--camera-rate`` Hz,
  256x256 rgb8 (target >= 30 Hz) and the shape received;
- ``load``: ``--clients`` concurrent clients x ``--load-calls`` /gqs calls each, every
  client keeping one request in flight; counts answered and dropped (target: 0 dropped).

Usage: ``python bench/bench_ros.py [--domain 139] [--calls 500]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from fourpin_ros.conversions import msg_to_image
from fourpin_ros.processes import Processes, spin_until, spin_until_done
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from tqdm import tqdm

from fourpin_msgs.srv import EvaluateGrasp, PlanGrasp


def wait_future(node: Node, future: Any, timeout: float) -> Any:
    """Spin ``node``'s executor until ``future`` is done; TimeoutError after ``timeout`` s."""
    if not spin_until_done(node.executor, future, timeout):
        raise TimeoutError(f'no answer within {timeout} s')
    return future.result()


def gqs_request(grasp: Any, shape: str) -> EvaluateGrasp.Request:
    """An /gqs request scoring ``grasp`` (fourpin_msgs/Grasp) on a named shape."""
    return EvaluateGrasp.Request(shape=shape, p1=grasp.p1, p2=grasp.p2, q=grasp.q, r=grasp.r,
                                 x=grasp.x, y=grasp.y, gamma=grasp.gamma)


def bench_latency(node: Node, req: EvaluateGrasp.Request, calls: int) -> dict[str, float]:
    """Round-trip times (ms) of ``calls`` sequential /gqs calls."""
    cli = node.create_client(EvaluateGrasp, '/gqs')
    wait_future(node, cli.call_async(req), 30.0)  # warm the cache
    times = []
    for _ in tqdm(range(calls), desc='/gqs latency', file=sys.stderr):
        t0 = time.perf_counter()
        res = wait_future(node, cli.call_async(req), 10.0)
        times.append(1e3 * (time.perf_counter() - t0))
        if not res.success:
            raise RuntimeError(f'/gqs failed: {res.message}')
    t = np.array(times)
    return {'p50': float(np.percentile(t, 50)), 'p99': float(np.percentile(t, 99)),
            'mean': float(t.mean()), 'calls': calls}


def bench_camera(node: Node, seconds: float) -> dict[str, Any]:
    """Messages per second delivered on /camera/image_raw over ``seconds`` s."""
    stamps: list[float] = []
    shape: list[tuple[int, ...]] = []

    def on_image(msg: Image) -> None:
        stamps.append(time.perf_counter())
        if not shape:
            shape.append(msg_to_image(msg).shape)

    sub = node.create_subscription(Image, '/camera/image_raw', on_image,
                                   qos_profile_sensor_data)
    spin_until(node.executor, lambda: stamps, 30.0)   # wait for the first frame
    stamps.clear()
    spin_until(node.executor, lambda: False, seconds)
    node.destroy_subscription(sub)
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0
    return {'delivered_hz': rate, 'messages': len(stamps), 'seconds': seconds,
            'shape': list(shape[0]) if shape else None}


def bench_load(node: Node, req: EvaluateGrasp.Request, clients: int, calls: int,
               timeout: float) -> dict[str, Any]:
    """``clients`` clients, each with one /gqs request in flight, ``calls`` calls each."""
    clis = [node.create_client(EvaluateGrasp, '/gqs') for _ in range(clients)]
    sent = [0] * clients
    ok = [0] * clients
    failed = [0] * clients
    done = threading.Event()
    bar = tqdm(total=clients * calls, desc='load', file=sys.stderr)

    def send(i: int) -> None:
        sent[i] += 1
        clis[i].call_async(req).add_done_callback(lambda f, i=i: answered(i, f))

    def answered(i: int, future: Any) -> None:
        res = future.result()
        if res is not None and res.success:
            ok[i] += 1
        else:
            failed[i] += 1
        bar.update()
        if sent[i] < calls:
            send(i)
        elif sum(ok) + sum(failed) == clients * calls:
            done.set()

    for c in clis:
        c.wait_for_service(timeout_sec=10.0)
    t0 = time.perf_counter()
    for i in range(clients):
        send(i)
    spin_until(node.executor, done.is_set, timeout)
    wall = time.perf_counter() - t0
    bar.close()
    answered_n = sum(ok) + sum(failed)
    return {'clients': clients, 'calls_per_client': calls, 'answered': answered_n,
            'succeeded': sum(ok), 'dropped': clients * calls - answered_n,
            'wall_s': wall, 'calls_per_s': answered_n / wall}


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print its JSON."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', 139)))
    p.add_argument('--calls', type=int, default=500)
    p.add_argument('--camera-rate', type=float, default=30.0)
    p.add_argument('--camera-seconds', type=float, default=5.0)
    p.add_argument('--clients', type=int, default=8)
    p.add_argument('--load-calls', type=int, default=200)
    args = p.parse_args(argv)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    procs = Processes(Path(tempfile.mkdtemp(prefix='fourpin_bench_')), env)
    rclpy.init(domain_id=args.domain)
    node = Node('bench_ros')
    executor = SingleThreadedExecutor()  # one executor for every wait (node.executor)
    executor.add_node(node)
    try:
        procs.start('fourpin_gqs', 'gqs_node')
        plan_cli = node.create_client(PlanGrasp, '/plan_grasp')
        if not plan_cli.wait_for_service(timeout_sec=60.0):
            procs.check()
            raise TimeoutError('/plan_grasp not available')
        planned = wait_future(node, plan_cli.call_async(PlanGrasp.Request(shape='H')), 60.0)
        if not planned.success:
            raise RuntimeError(f'/plan_grasp failed: {planned.message}')
        req = gqs_request(planned.grasp, 'H')
        out = {'gqs_latency_ms': bench_latency(node, req, args.calls),
               'load': bench_load(node, req, args.clients, args.load_calls, 120.0)}
        # the simulator last: its physics and rendering would load the CPU of the above
        procs.start('fourpin_sim', 'sim_node', ['-p', f'camera_rate:={args.camera_rate}'])
        out['camera'] = dict(bench_camera(node, args.camera_seconds),
                             configured_hz=args.camera_rate)
        procs.check()
        print(json.dumps(out, indent=2))
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        procs.stop()


if __name__ == '__main__':
    main()
