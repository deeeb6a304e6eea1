"""
grasp_cell: the whole grasping cell without launch files.

Starts sim_node, gqs_node and grasp_node as separate processes (the executables that
``ros2 run`` would start; sim_node as fast as the CPU allows and every node on its
simulated time, ``use_sim_time``), waits until their services and the grasp action are
available, runs N grasps per object through the graph (/sim/spawn_object, then the
/fourpin/execute_grasp action, its stages printed as they come) and prints a results
table: object, held, held under the disturbance (5 N by default), certified (form
closure, not friction), planning time.
Ctrl-C, or any node dying, shuts the cell down cleanly and says which node it was.

Usage: ``ros2 run fourpin_policy grasp_cell [--objects H,X,...|random:N] [--trials N]
[--method policy|planner|plain_policy] [--disturbance 5.0] [--json] [--sheet PATH]``. Object
poses are drawn uniformly in the spawn area of config/sim.yaml (``--seed``). The run's
contact sheet (a PNG, one panel per grasp where the physics left it:
``fourpin.evaluation.contact_sheet``) goes to ``--sheet`` (default: contact_sheet.png in
the log folder); its path is printed at the end.

Table 2 through the graph: ``grasp_cell --set test --count 20 --trials 2 --json`` runs the
protocol of ``fourpin table2`` (the first ``--count`` objects of an object set, each
spawned as a polygon at the trial's seeded pose with the robot reset, the goal carrying the
trial's seeds) and prints its result, the same keys as ``fourpin table2 --json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from fourpin_ros.conversions import msg_to_polygon, polygon_to_msg, result_to_trial
from fourpin_ros.processes import ClientGraph, NodeDied, Processes
from rclpy.executors import ExternalShutdownException

from fourpin import config, shapes
from fourpin.evaluation import table2 as _table2
from fourpin.evaluation.contact_sheet import Panel, contact_sheet
from fourpin.planar import uniform_pose
from fourpin.provenance import command_line
from fourpin.sequence import Trial
from fourpin_msgs.action import ExecuteGrasp
from fourpin_msgs.msg import GraspResult
from fourpin_msgs.srv import Disturb, EvaluateGrasp, GraspState, PlanGrasp, SpawnObject

# (package, executable) of the cell's nodes, in start order.
NODES = (('fourpin_sim', 'sim_node'), ('fourpin_gqs', 'gqs_node'),
         ('fourpin_policy', 'grasp_node'))
# Services that must be available before the cell is ready (and the grasp action):
# (type, name), as ClientGraph.wait_ready takes them.
SERVICES = ((SpawnObject, 'sim/spawn_object'), (Disturb, 'sim/disturb'),
            (GraspState, 'sim/grasp_state'), (EvaluateGrasp, 'gqs'), (PlanGrasp, 'plan_grasp'))
GRASP = 'fourpin/execute_grasp'


class CellClient(ClientGraph):
    """The cell's client side: waits for the graph and runs grasp trials through it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Take :class:`ClientGraph`'s arguments (``CellClient.create`` makes them)."""
        super().__init__(*args, **kwargs)
        self.panels: list[Panel] = []       # the contact sheet's: one per grasp, in order

    def grasp(self, goal: ExecuteGrasp.Goal, timeout: float) -> ExecuteGrasp.Result:
        """Run the grasp action; its stages go to stderr as feedback arrives."""
        def stage(feedback: Any) -> None:
            print(f'[grasp_cell]   {feedback.stage} ({feedback.elapsed:.1f} s)', file=sys.stderr)

        _status, res = self.send_goal(ExecuteGrasp, GRASP, goal, timeout, feedback=stage)
        if res is None:
            return ExecuteGrasp.Result(success=False, message=f'{GRASP} rejected the goal')
        return res

    def trial(self, shape: str, seed: int, pose: tuple[float, float, float], method: str,
              disturbance: float, timeout: float) -> dict[str, Any]:
        """
        Spawn an object at world pose (x, y, yaw) and run one grasp; return a table row.

        ``shape`` names a paper shape; '' spawns the seeded random object ``seed``.
        """
        x, y, yaw = pose
        spawn = self.call(SpawnObject, 'sim/spawn_object', SpawnObject.Request(
            shape=shape, seed=seed, random_pose=False, x=x, y=y, yaw=yaw, reset_robot=True),
            timeout)
        if not spawn.success:
            return {'object': shape or f'random_{seed}', 'ok': False, 'held': False,
                    'held_disturbed': False, 'certified': False,
                    'planning_time_s': float('nan'), 'message': f'spawn failed: {spawn.message}'}
        res = self.grasp(ExecuteGrasp.Goal(method=method, disturb=disturbance > 0,
                                           disturbance_n=disturbance), timeout)
        r = res.result
        self.panels.append(sheet_panel(spawn.object_name, msg_to_polygon(spawn.polygon), r))
        return {'object': spawn.object_name, 'ok': bool(res.success),
                'held': bool(r.held), 'held_disturbed': bool(r.held_under_disturbance),
                'certified': bool(r.certified), 'planning_time_s': float(r.planning_time_s),
                'message': res.message}

    def table2_trial(self, poly: np.ndarray, index: int, k: int, seed: int, method: str,
                     force: float, timeout: float) -> Trial:
        """
        Run trial ``k`` of object ``index`` (polygon ``poly``, m) as ``fourpin table2`` does.

        The object stands at the trial's seeded pose, the robot reset; the goal carries the
        trial's seeds. Returns the :class:`fourpin.sequence.Trial` of the result.
        """
        area = config.load('sim')['objects']['spawn_area']
        x, y, yaw = uniform_pose(np.random.default_rng([seed, index, k, 0]), area)
        spawn = self.call(SpawnObject, 'sim/spawn_object', SpawnObject.Request(
            polygon=polygon_to_msg(poly), x=x, y=y, yaw=yaw, reset_robot=True), timeout)
        if not spawn.success:
            raise ValueError(f'object {index}: spawn failed: {spawn.message}')
        res = self.grasp(ExecuteGrasp.Goal(method=method, disturb=True, disturbance_n=force,
                                           seed=seed, object_index=index, trial=k), timeout)
        if not res.success:
            raise ValueError(f'object {index} trial {k}: {res.message}')
        self.panels.append(sheet_panel(f'object {index}, trial {k}',
                                       msg_to_polygon(spawn.polygon), res.result))
        return result_to_trial(res.result, index, k, res.message)


def sheet_panel(name: str, polygon: np.ndarray, r: GraspResult) -> Panel:
    """Return the contact-sheet panel of the GraspResult ``r`` of the object ``polygon`` (m)."""
    closed = r.grasp.q > 0.0            # grasp_node fills the grasp in only after a close
    o = r.object_in_gripper
    return Panel(name, polygon, (r.grasp.p1, r.grasp.p2, r.grasp.q, r.grasp.r) if closed
                 else None, (o.x, o.y, o.theta) if closed else None,
                 tuple(bool(c) for c in r.contacts), bool(r.held), bool(r.certified))


def write_sheet(panels: list[Panel], path: Path, method: str) -> None:
    """Write the contact sheet of the run's grasps to ``path``, their tallies in its title."""
    n = len(panels)
    held, cert = sum(p.held for p in panels), sum(p.certified for p in panels)
    contact_sheet(panels, path, title=f'grasp_cell, {method}: held {held}/{n}, '
                                      f'certified {cert}/{n}')


def object_list(spec: str) -> list[tuple[str, int]]:
    """
    Expand ``--objects`` into (shape, seed) pairs.

    Shape names stand for themselves (seed unused); ``random:N`` gives the first N
    held-out random objects (shape '', their generator seeds). ValueError if unknown.
    """
    from fourpin.random_objects import seed_start

    out: list[tuple[str, int]] = []
    start = seed_start('test')
    for item in spec.split(','):
        if item.startswith('random:'):
            n = item.split(':', 1)[1]
            if not n.isdigit() or int(n) < 1:
                raise ValueError(f"'{item}': random:N needs a positive integer N")
            out += [('', start + k) for k in range(int(n))]
        elif item in shapes.NAMES:
            out.append((item, 0))
        else:
            raise ValueError(f"unknown object '{item}'; choose from {', '.join(shapes.NAMES)} "
                             'or random:N')
    return out


def random_poses(n: int, seed: int) -> list[tuple[float, float, float]]:
    """``n`` planar world poses (m, m, rad) uniform in the spawn area of config/sim.yaml."""
    area = config.load('sim')['objects']['spawn_area']
    rng = np.random.default_rng(seed)
    return [uniform_pose(rng, area) for _ in range(n)]


def format_table(rows: list[dict[str, Any]], disturbance: float) -> str:
    """Render trial rows as a plain-text table with a success-rate footer."""
    col = f'held {disturbance:g} N'
    lines = [f"{'object':<15} {'held':>5} {col:>9} {'certified':>9} {'plan ms':>8}  message",
             '-' * 74]
    for r in rows:
        lines.append(f"{r['object']:<15} {_yes(r['held']):>5} "
                     f"{_yes(r['held_disturbed']):>9} {_yes(r['certified']):>9} "
                     f"{1e3 * r['planning_time_s']:>8.1f}  {r['message'][:60]}")
    n = max(len(rows), 1)
    held = sum(r['held'] for r in rows)
    held_d = sum(r['held_disturbed'] for r in rows)
    cert = sum(r['certified'] for r in rows)
    lines.append('-' * 74)
    lines.append(f"{'success':<15} {held / n:>5.0%} {held_d / n:>9.0%} {cert / n:>9.0%}")
    return '\n'.join(lines)


def _yes(b: bool) -> str:
    return 'yes' if b else 'no'


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Parse the cell's command line (ROS arguments removed)."""
    p = argparse.ArgumentParser(prog='grasp_cell', description=__doc__.split('\n\n')[0])
    p.add_argument('--objects', default=','.join(shapes.NAMES),
                   help='comma-separated shape names and/or random:N (the first N held-out '
                        'random objects); default: the paper\'s 8 shapes')
    p.add_argument('--trials', type=int, default=1, help='grasps per object (default 1)')
    p.add_argument('--method', choices=('policy', 'planner', 'plain_policy'), default='policy',
                   help='grasp choice: the learned method (VAE+PPO aimed at its valleys), '
                        'the synthetic planner or the plain VAE+PPO policy')
    p.add_argument('--policy', type=Path, default=None,
                   help='PPO policy file for grasp_node (default: config/learn.yaml ppo.out)')
    p.add_argument('--allow-untrusted', action='store_true',
                   help='let grasp_node load a policy whose SHA-256 is not its sidecar\'s')
    p.add_argument('--disturbance', type=float, default=5.0,
                   help='disturbance force in N after lifting (0: none; default 5)')
    p.add_argument('--seed', type=int, default=0, help='seed of the object poses')
    p.add_argument('--real-time-factor', type=float, default=0.0,
                   help='sim_node real_time_factor (default 0: as fast as the CPU allows; '
                        'every node runs with use_sim_time)')
    p.add_argument('--camera-rate', type=float, default=10.0,
                   help='sim_node camera_rate, Hz (default 10)')
    p.add_argument('--ready-timeout', type=float, default=60.0,
                   help='s to wait for the nodes to come up')
    p.add_argument('--trial-timeout', type=float, default=120.0, help='s per service call')
    p.add_argument('--log-dir', type=Path, default=None,
                   help='folder for the nodes\' output (default: a temporary folder)')
    p.add_argument('--json', action='store_true', help='print the rows as JSON instead')
    p.add_argument('--sheet', type=Path, default=None,
                   help='write the contact sheet of the grasps (a PNG) here (default: '
                        'contact_sheet.png in the log folder)')
    p.add_argument('--set', default=None,
                   help='run the Table 2 protocol on this object set instead (test, test2, '
                        'validation, families, family:NAME; fourpin table2 --set)')
    p.add_argument('--count', type=int, default=20,
                   help='with --set: the first N objects of the set (default 20)')
    p.add_argument('--out', type=Path, default=None,
                   help='with --set: also write the JSON result here')
    p.add_argument('--record', type=Path, default=None, metavar='DIR',
                   help='record every topic of the cell during the run into the rosbag2 '
                        '(MCAP) bag DIR, a new folder; `ros2 bag info DIR` shows it')
    args = p.parse_args(argv)
    if args.trials < 1:
        p.error('--trials must be >= 1')
    if not 0.0 <= args.disturbance <= 100.0:
        p.error('--disturbance must be in [0, 100] N')
    if not (args.real_time_factor == 0.0 or 1.0 <= args.real_time_factor <= 100.0):
        p.error('--real-time-factor must be 0 (as fast as possible) or in [1, 100]')
    if not 0.5 <= args.camera_rate <= 120.0:
        p.error('--camera-rate must be in [0.5, 120] Hz')
    if args.record is not None and args.record.exists():
        p.error(f'--record: {args.record} already exists')
    try:
        args.object_list = object_list(args.objects)
        if args.set is not None:
            from fourpin.random_objects import object_set

            if not 1 <= args.count <= 1000:
                raise ValueError('--count must be in [1, 1000]')
            args.polygons = object_set(args.set, args.count)
    except ValueError as e:
        p.error(str(e))
    return args


def run_table2(client: CellClient, args: argparse.Namespace, out: list[Any],
               walls: list[float]) -> int:
    """
    Run the Table 2 protocol through the graph.

    Appends each Trial to ``out`` and its wall time (s, spawn included) to ``walls``.
    """
    from tqdm import tqdm

    bar = tqdm(total=len(args.polygons) * args.trials, desc=f'graph table2 {args.method}',
               unit='trial', file=sys.stderr)
    for index, poly in enumerate(args.polygons):
        for k in range(args.trials):
            t0 = time.monotonic()
            out.append(client.table2_trial(poly, index, k, args.seed, args.method,
                                           args.disturbance, args.trial_timeout))
            walls.append(time.monotonic() - t0)
            bar.update()
    bar.close()
    return 0


def table2_result(args: argparse.Namespace, trials: list[Any], wall_s: float,
                  walls: list[float]) -> dict:
    """
    Return the ``fourpin table2`` JSON object of the graph's trials, with provenance.

    Each trial's wall time is in ``trial_wall_s``.
    """
    res = _table2.summarise(args.method, trials, len(args.polygons), args.trials, args.seed,
                            args.disturbance, 1, wall_s)
    res['trial_wall_s'] = [round(w, 3) for w in walls]
    res['attempts'], res['object_set'], res['resumed_trials'] = 1, args.set, 0
    if args.method in _table2.POLICY_METHODS:
        res['policy_sha256'] = _table2.policy_sha256(
            None if args.policy is None else str(args.policy))
    res['through'] = 'ros graph (grasp_cell)'
    res['command'] = command_line('ros2 run fourpin_policy grasp_cell')
    return res


def main(argv: list[str] | None = None) -> int:
    """Run the cell; exit code 0 when every trial ran, 1 on a failure, 130 on Ctrl-C."""
    args_all = rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)
    args = parse_args(args_all[1:])
    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix='fourpin_cell_'))
    procs = Processes(log_dir)
    rclpy.init()
    client = None
    rc = 0
    rows: list[dict[str, Any]] = []
    trials: list[Any] = []
    walls: list[float] = []   # each trial's wall time, s
    bag = ExitStack()   # the --record bag: finished however the run ends
    try:
        if args.record is not None:     # on a recorder node of its own, spun in a thread
            from ros2lite.bag import recording

            bag.enter_context(recording(args.record, node_name='grasp_cell_recorder'))
        sim_time = ['-p', 'use_sim_time:=true']     # every node follows sim_node's /clock
        node_args = {'sim_node': [*sim_time, '-p', f'real_time_factor:={args.real_time_factor}',
                                  '-p', f'camera_rate:={args.camera_rate}'],
                     'gqs_node': sim_time,
                     'grasp_node': [*sim_time, '-p', f'method:={args.method}']}
        if args.policy is not None:
            node_args['grasp_node'] += ['-p', f'policy_path:={args.policy.resolve()}']
        if args.allow_untrusted:
            node_args['grasp_node'] += ['-p', 'allow_untrusted_policy:=true']
        for pkg, exe in NODES:
            procs.start(pkg, exe, node_args.get(exe))
        client = CellClient.create(procs, 'grasp_cell')
        print(f'[grasp_cell] starting nodes (logs in {log_dir}) ...', file=sys.stderr)
        client.wait_ready(SERVICES, [(ExecuteGrasp, GRASP)], args.ready_timeout)
        print('[grasp_cell] ready', file=sys.stderr)
        if args.set is not None:
            t0 = time.monotonic()
            rc = run_table2(client, args, trials, walls)
            wall = time.monotonic() - t0
            args.object_list = []
        poses = iter(random_poses(len(args.object_list) * args.trials, args.seed))
        for shape, seed in args.object_list:
            for _ in range(args.trials):
                rows.append(client.trial(shape, seed, next(poses), args.method,
                                         args.disturbance, args.trial_timeout))
                r = rows[-1]
                print(f"[grasp_cell] {r['object']}: held={r['held']} "
                      f"held_disturbed={r['held_disturbed']} certified={r['certified']}",
                      file=sys.stderr)
        rc = 0 if all(r['ok'] for r in rows) else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        print('[grasp_cell] interrupted: shutting down', file=sys.stderr)
        rc = 130
    except (NodeDied, TimeoutError, FileNotFoundError, ValueError) as e:
        print(f'[grasp_cell] stopping: {e}', file=sys.stderr)
        rc = 1
    finally:
        procs.stop()
        bag.close()
        if client is not None:
            client.close()
        rclpy.try_shutdown()
    if trials:
        res = table2_result(args, trials, wall if rc == 0 else float('nan'), walls)
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(res, indent=1) + '\n')
        print(json.dumps(res) if args.json else _table2.format_table(res))
    if rows:
        if args.json:
            print(json.dumps({'method': args.method, 'disturbance_n': args.disturbance,
                              'trials': rows}))
        else:
            print(format_table(rows, args.disturbance))
    if client is not None and client.panels:
        sheet = args.sheet or log_dir / 'contact_sheet.png'
        try:
            write_sheet(client.panels, sheet, args.method)
            print(f'[grasp_cell] contact sheet: {sheet}', file=sys.stderr)
        except OSError as e:
            print(f'[grasp_cell] no contact sheet: {e}', file=sys.stderr)
            rc = rc or 1
    return rc


if __name__ == '__main__':
    sys.exit(main())
