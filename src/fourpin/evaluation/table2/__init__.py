"""Table 2 of the paper: ``fourpin table2 [--objects N] [--trials K] --method planner|policy``.

Each of ``N`` objects of a set (``--set``, default the held-out ``random_objects.test_set``)
gets ``K`` trials (default 5) in the PyBullet cell (:class:`fourpin.sim.cell.GraspCell`):
the object is spawned at a seeded random pose in the workspace, then the grasp sequence
runs, :class:`fourpin.sequence.GraspSequence`, the same code that the ROS ``grasp_node``
runs through the graph: locate, view, plan (timed), approach, close, lift, hold (no force,
5 s: success *without disturbance*), push (exactly ``--force`` N, default 5, in a random
planar direction for 5 s: success *with 5 N*), certify (form, not friction: the grasp
closed again without friction, its weight carried, pushed 5 N at and off the centre of
mass, and the closure of the contacts reached: ``certified``), then optionally
(``--beyond F ...``) larger forces on the same grasp for the success-vs-disturbance curve.
Thresholds: the object's pose in {G} moves < 2 mm and < 2 deg (config/sim.yaml).

Success requires all four pins to touch the object after the close (step 5): a grasp on
fewer pins is not a form closure, whatever friction makes of it. The paper counts an
object that "stayed stable"; so a grasp that failed step 5 only on its contacts but
is in the hand after the lift still gets steps 6 and 7, and the result also gives the
rates *any contacts* (``success_rate_any_contacts``, ``success_rate_5n_any_contacts``):
lifted and still, however many pins touch.

``--attempts N`` (default 1, one close per trial as in the paper) lets a trial re-grasp:
after a close on which not all four pins touch, the gripper opens where it is
(:meth:`GraspSequence.release`), backs off and the trial locates, views and plans again,
up to N closes; the last close is lifted whatever its contacts. The policy then sees the
object in a turned canonical frame (``fourpin.methods.REGRASP_TURNS``: its other end
first), as the same view would give the same failed grasp again.

Methods: ``planner`` (the synthetic planner on the camera's contour), ``policy`` (the
learned method: VAE+PPO proposals aimed at their valleys' bottoms,
:meth:`fourpin.learn.policy.GraspPolicy.plan`) and ``plain_policy`` (the VAE+PPO action
alone, as in the paper). Objects come from ``--set`` (:func:`fourpin.random_objects.object_set`:
``test`` by default; ``validation`` and ``families_validation`` for choosing settings;
``test2`` to ``test5``, ``families``, ``families2``, ``families3``, ``families4``,
``family:<name>``).

Trial seeds are ``(seed, object, trial)``, so all methods see the same object poses and
forces. Planning time is the mean wall time of the plan's timed call. The result prints
beside the paper's rows; ``--json`` prints one JSON object with ``success_rate``,
``success_rate_5n``, ``success_rate_certified`` and ``planning_time_s`` (the contract),
plus ``policy_sha256`` for the learned methods and the ``command``; ``--out`` also writes
it and journals finished objects to ``<out>.partial.jsonl``: rerunning a killed command
resumes. Units: m, rad, N, s.

The package: :mod:`~fourpin.evaluation.table2.runner` (:class:`Runner`, :func:`run`),
:mod:`~fourpin.evaluation.table2.journal` (:class:`Journal`, :func:`fingerprint`,
:func:`policy_sha256`), :mod:`~fourpin.evaluation.table2.report` (:data:`PAPER_ROWS`,
:func:`summarise`, :func:`format_table`) and :mod:`~fourpin.evaluation.table2.cli`
(``fourpin table2``); the names here are theirs.
"""

from __future__ import annotations

from fourpin.evaluation.table2.cli import register
from fourpin.evaluation.table2.journal import Journal, fingerprint, policy_sha256, trial_from_json
from fourpin.evaluation.table2.report import PAPER_ROWS, by_family, format_table, summarise
from fourpin.evaluation.table2.runner import Runner, run
from fourpin.methods import METHODS, POLICY_METHODS
from fourpin.sequence import Trial

__all__ = ["METHODS", "PAPER_ROWS", "POLICY_METHODS", "Journal", "Runner", "Trial", "by_family",
           "fingerprint", "format_table", "policy_sha256", "register", "run", "summarise",
           "trial_from_json"]
