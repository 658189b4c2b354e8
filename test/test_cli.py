"""The delta-balance command: JSON figures that agree with the library, one-line errors."""

import json

from delta_balance import load_robot, plan_move
from delta_balance.cli import main
from delta_balance.planning.paper import PAPER_MOVE
import numpy as np
import pytest


def run(capsys, *argv):
    code = main(list(argv))
    return code, capsys.readouterr()


def test_plan_json_has_the_figures_and_samples(capsys):
    code, out = run(capsys, 'plan', '--start', '0,0,-1', '--goal', '0.3,0.2,-0.9',
                    '--duration', '0.1264', '--payload', '4', '--json')
    assert code == 0
    figures = json.loads(out.out)
    plan = plan_move(load_robot(), PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration, 4.0)
    assert figures['joint_names'] == list(plan.joint_names)
    assert figures['alpha_end'] == pytest.approx(plan.joint_positions[-1].tolist())
    assert figures['com_end'] == pytest.approx(plan.com_positions[-1].tolist())
    assert figures['moving_mass'] == pytest.approx(29.5)
    assert figures['peak_shaking_force'] == pytest.approx(plan.peak_shaking_force)
    assert figures['peak_shaking_moment'] == pytest.approx(plan.peak_shaking_moment)
    assert figures['peak_joint_torque'] == pytest.approx(plan.peak_joint_torque, abs=1e-5)
    assert figures['max_platform_path_deviation'] > 0
    assert np.array(figures['joint_positions']).shape == (len(figures['t']), 3)
    assert np.array(figures['platform_positions'])[-1] == pytest.approx(PAPER_MOVE.goal)


def test_compare_json_reports_reductions_and_bound(capsys):
    code, out = run(capsys, 'compare', '--json')
    figures = json.loads(out.out)
    balanced, baseline = figures['profiles']
    assert (balanced['profile'], baseline['profile']) == ('com_bangbang', 'platform_quintic')
    assert figures['force_reduction'] == pytest.approx(
        1 - balanced['peak_shaking_force'] / baseline['peak_shaking_force'])
    assert figures['lower_bound_force'] == pytest.approx(balanced['peak_shaking_force'],
                                                         rel=1e-3)


def test_compare_prints_a_table(capsys):
    code, out = run(capsys, 'compare', '--payload', '4')
    assert code == 0
    assert 'com_bangbang' in out.out and 'reduction' in out.out and '30.8%' in out.out


@pytest.mark.parametrize('argv, message', [
    (['plan', '--start', '0,0', '--goal', '0,0,-1', '--duration', '1'], 'X,Y,Z'),
    (['plan', '--start', '0,0,-1', '--goal', '0,0,-3', '--duration', '1'], 'out of reach'),
    (['plan', '--start', '0,0,-1', '--goal', '0,0,-1.1', '--duration', '-1'], 'must be > 0'),
    (['plan', '--start', '0,0,-1', '--goal', '0.3,0.2,-0.9', '--duration', '0.05'],
     'shortest duration'),
    (['compare', '--payload', '-2'], 'payload'),
    (['compare', '--robot', '/nonexistent.yaml'], 'nonexistent.yaml'),
])
def test_bad_arguments_exit_2_with_one_line(capsys, argv, message):
    with pytest.raises(SystemExit) as exited:
        main(argv)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err
    assert err.strip().splitlines()[-1].startswith('delta-balance')
