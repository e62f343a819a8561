"""
evo, a third-party trajectory evaluator, reads ``truth/pose`` from a ``quat_ref bag`` bag.

Its APE (rotation angle) is zero for the truth against itself, and equals the angle of a known
constant rotation for a copy of the truth rotated by it (written as a second PoseStamped topic).
``quat_ref evaluate`` reports the same angle for that copy, and so does the ``evo_ape bag2``
command line of docs/evaluation.md run as written, in degrees; evo's default relation, the
translation part, shows only zeros (the truth has zero position).
"""

import json
import math
import os
import subprocess
import sys

from derived_bags import derive_bag, estimate_messages, read_truth
from evo.core.metrics import PoseRelation
from evo.main_ape import ape
from evo.tools.file_interface import read_bag_trajectory
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import Reader
from scipy.spatial.transform import Rotation

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The constant body-frame rotation of the copy: 0.03 rad about a skew axis.
ROTATION = numpy.array([0.01, -0.02, 0.02])


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Return a bag of quat_ref bag plus /estimate/pose: truth/pose rotated by ROTATION."""
    folder = tmp_path_factory.mktemp('evo')
    source = str(folder / 'truth')
    write_bag(resolve({'k1': 0.048, 'k2': 0.012, 'k3': 0.012, 'dt': 0.05, 'duration': 100.0}),
              source)
    stamps, truth = read_truth(source)
    rotated = truth * Rotation.from_rotvec(ROTATION)
    path = str(folder / 'with_estimate')
    derive_bag(source, path,
               {'/estimate/pose': estimate_messages('pose_stamped', stamps, rotated)})
    return source, path


def rotation_ape(reference, estimate) -> dict:
    """Return evo's APE statistics of the rotation angle, rad."""
    return ape(reference, estimate, PoseRelation.rotation_angle_rad).stats


def test_evo_sees_zero_error_of_truth_against_itself(bag):
    """The evo reader gets all 2001 poses of truth/pose; APE against itself is zero."""
    with Reader(bag[0]) as reader:
        truth = read_bag_trajectory(reader, '/truth/pose')
        again = read_bag_trajectory(reader, '/truth/pose')
    assert truth.num_poses == 2001
    assert numpy.allclose(truth.timestamps, numpy.arange(2001) * 0.05, rtol=0, atol=1e-9)
    stats = rotation_ape(truth, again)
    assert stats['max'] == 0.0 and stats['rmse'] == 0.0


def test_evo_and_evaluate_agree_on_a_rotated_copy(bag, capsys, tmp_path):
    """The APE of evo and quat_ref evaluate both report |ROTATION| at every pose."""
    with Reader(bag[1]) as reader:
        truth = read_bag_trajectory(reader, '/truth/pose')
        rotated = read_bag_trajectory(reader, '/estimate/pose')
    angle = numpy.linalg.norm(ROTATION)
    stats = rotation_ape(truth, rotated)
    assert stats['min'] == pytest.approx(angle, rel=1e-9)
    assert stats['max'] == pytest.approx(angle, rel=1e-9)
    report = tmp_path / 'report.json'
    assert main(['evaluate', bag[1], '--estimate', '/estimate/pose', '--report',
                 str(report)]) == 0
    capsys.readouterr()
    data = json.loads(report.read_text())
    assert data['count'] == 2001
    assert data['max_rad'] == pytest.approx(stats['max'], rel=1e-9)
    assert data['rms_rad'] == pytest.approx(stats['rmse'], rel=1e-9)


def documented_evo_command() -> list:
    """Return docs/evaluation.md's ``evo_ape`` command line, split into words."""
    with open(os.path.join(REPOSITORY, 'docs', 'evaluation.md'), encoding='utf-8') as stream:
        lines = [line for line in stream.read().splitlines() if line.startswith('evo_ape ')]
    assert len(lines) == 1
    return lines[0].split()


def run_evo_ape(arguments: list, home: str) -> dict:
    """
    Run the installed evo_ape with ``arguments``; return its printed statistics.

    :param arguments: the arguments after ``evo_ape``.
    :param home: a HOME for evo's settings file, which it creates on first use.
    """
    script = os.path.join(os.path.dirname(sys.executable), 'evo_ape')
    environment = {**os.environ, 'HOME': home, 'MPLBACKEND': 'Agg'}
    result = subprocess.run([script, *arguments], capture_output=True, text=True, timeout=300,
                            env=environment, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    rows = [line.split() for line in result.stdout.splitlines()]
    return {row[0]: float(row[1]) for row in rows if len(row) == 2
            and row[0] in ('max', 'mean', 'min', 'rmse', 'std')}


def test_the_documented_evo_command_reports_the_rotation_and_the_default_only_zeros(
        bag, tmp_path):
    """The docs' evo_ape gives |ROTATION| in degrees; without --pose_relation, zeros."""
    words = documented_evo_command()
    assert words[:2] == ['evo_ape', 'bag2'] and words[3] == '/truth/pose'
    arguments = ['bag2', bag[1], '/truth/pose', '/estimate/pose', *words[5:]]
    stats = run_evo_ape(arguments, str(tmp_path))
    angle_deg = math.degrees(numpy.linalg.norm(ROTATION))
    for name in ('max', 'mean', 'min', 'rmse'):
        assert stats[name] == pytest.approx(angle_deg, rel=1e-6), name
    translation = run_evo_ape(arguments[:4], str(tmp_path))
    assert set(translation) == {'max', 'mean', 'min', 'rmse', 'std'}
    assert all(value == 0.0 for value in translation.values())
