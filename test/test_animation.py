"""delta-balance render --animate: a GIF per profile, one camera, the moves differ."""

from delta_balance.cli import main
from delta_balance.planning.paper import BALANCED, BASELINE
from delta_balance.sim import scene
import numpy as np
from PIL import Image
import pytest

FRAMES = 7  # frame 1 is 24 ms into the move: the quintic near its peak force, 2.1 kN
SIZE = 240
ROBOT = slice(SIZE // 10, SIZE * 3 // 4)  # rows between the title and the legend


def frames_of(path):
    """Return a GIF's frame count, as pillow reads it, and its frames as RGB arrays."""
    with Image.open(path) as image:
        count = image.n_frames
        frames = []
        for index in range(count):
            image.seek(index)
            frames.append(np.asarray(image.convert('RGB'), dtype=int))
    return count, frames


@pytest.fixture(scope='module')
def animations(tmp_path_factory):
    folder = tmp_path_factory.mktemp('gif')
    paths = {}
    for profile in (BALANCED, BASELINE):
        paths[profile] = folder / f'{profile}.gif'
        assert main(['render', '--animate', str(paths[profile]), '--profile', profile,
                     '--frames', str(FRAMES), '--size', str(SIZE)]) == 0
    return paths


def test_the_gif_has_the_frames_asked_for(animations):
    for path in animations.values():
        count, frames = frames_of(path)
        assert count == FRAMES
        assert frames[0].shape == (SIZE, SIZE, 3)
        assert any(np.any(frame != frames[0]) for frame in frames[1:])  # it moves


def coloured(frame, name):
    """Mask of the pixels drawn in a part's colour (GIF palettes shift it a little)."""
    target = 255.0 * np.array(scene.COLOURS[name][:3])
    return np.abs(frame[ROBOT] - target).max(axis=-1) < 40.0


def arrow_length(frame):
    """Pixels from end to end of the shaking force's arrow (0 when none is drawn)."""
    rows, columns = np.nonzero(coloured(frame, 'shaking_force'))
    return float(np.hypot(np.ptp(rows), np.ptp(columns))) if len(rows) > 1 else 0.0


def test_two_profiles_share_the_camera_and_differ_in_their_shaking(animations):
    (_, balanced), (_, baseline) = (frames_of(path) for path in animations.values())
    # At rest at the start: the same arms from the same camera.
    first, second = coloured(balanced[0], 'upper_arms'), coloured(baseline[0], 'upper_arms')
    assert first.sum() > 100 and np.mean(first == second) > 0.999
    # The bang-bang shakes from its first step, the quintic not yet; neither once at rest.
    assert arrow_length(balanced[0]) > 10.0 and arrow_length(baseline[0]) < 3.0
    assert arrow_length(balanced[-1]) < 3.0 and arrow_length(baseline[-1]) < 3.0
    # 24 ms in, the quintic near its peak: 2.1 kN against the bang-bang's 1.5 kN.
    ratio = arrow_length(baseline[1]) / arrow_length(balanced[1])
    assert ratio == pytest.approx(2100.0 / 1513.0, rel=0.15), ratio


def test_a_bad_frame_count_is_refused(capsys, tmp_path):
    with pytest.raises(SystemExit) as exited:
        main(['render', '--animate', str(tmp_path / 'x.gif'), '--frames', '1'])
    assert exited.value.code == 2 and '--frames 1' in capsys.readouterr().err


def test_a_belt_cycle_s_gif_brings_the_next_object_in_along_the_belt(tmp_path):
    """One period on a belt: the object colour's pixels move as the belt brings one in."""
    from delta_balance.sim.scene import COLOURS

    path = tmp_path / 'belt.gif'
    assert main(['render', '--animate', str(path), '--conveyor-speed', '0.3', '--frames', '5',
                 '--size', str(SIZE)]) == 0
    count, frames = frames_of(path)
    assert count == 5
    target = 255.0 * np.array(COLOURS['objects'][:3])
    objects = [np.abs(frame[ROBOT] - target).max(axis=-1) < 40.0 for frame in frames]
    assert all(mask.sum() > 10 for mask in objects)
    assert np.mean(objects[0] != objects[-1]) > 1e-4


def test_a_belt_without_a_gif_is_refused(capsys, tmp_path):
    with pytest.raises(SystemExit) as exited:
        main(['render', '--conveyor-speed', '0.3', '--output', str(tmp_path / 'x.png')])
    assert exited.value.code == 2 and '--animate' in capsys.readouterr().err
