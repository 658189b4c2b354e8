"""
An animated GIF of a move: the simulated robot, the planned CoM path, the shaking force.

The plan is run on the PyBullet robot (:func:`delta_balance.sim.simulate`); each frame draws
:func:`delta_balance.sim.scene.robot_scene` at one servo step with matplotlib's 3-D axes,
its arrow the shaking force measured at that step.  Frames are evenly spaced over the move
and the rest after it.  The camera and the axes depend only on the robot and the move's
ends, so that the GIFs of two profiles of one move compare frame by frame.  A cycle with its
pick on a belt (:func:`animate_belt_cycle`) is drawn from the simulated period, the belt and
its objects with it.
"""

from delta_balance.model.kinematics import forward_kinematics
from delta_balance.model.mass_model import PointMasses
from delta_balance.sim.pick_place import simulate_cycle
from delta_balance.sim.run import simulate
from delta_balance.sim.scene import (ARROW, DISC, FORCE_SCALE, LINES, objects_part, Part,
                                     robot_scene, SPHERE, TEXT)
import numpy as np

FRAMES = 48
FRAME_RATE = 12.0  # frames per second of the GIF
FIGURE_SIZE = 4.8  # inches, whatever the size in pixels
ELEVATION, AZIMUTH = 18.0, -55.0  # degrees: the camera
POINTS_PER_METRE = 100.0  # line width and marker size, points, per metre of a part's scale
CIRCLE = np.linspace(0.0, 2.0 * np.pi, 65)
MARGIN = 0.1  # m around the robot at both ends of the move
ZOOM = 1.15  # of matplotlib's 3-D box, which leaves room for its (hidden) axes
BELT_LENGTH = 0.5  # m of belt drawn, centred on the pick
BELT_COLOUR = (0.3, 0.3, 0.3, 1.0)


def animate_move(robot, plan, path, frames=FRAMES, size=480, frame_rate=FRAME_RATE):
    """Write a GIF of ``frames`` frames, ``size`` pixels square, of ``plan`` on ``robot``."""
    result = simulate(robot, plan)
    masses = PointMasses.of(robot, plan.payload)
    rows = np.round(np.linspace(0, len(result.t) - 1, frames)).astype(int)
    scenes = ((robot_scene(robot, result.joint_positions[row], masses, plan.com_positions,
                           result.shaking_force[row]),
               f'{plan.profile}, {plan.payload:g} kg: t = {1e3 * result.t[row]:5.1f} ms (move: '
               f'{1e3 * plan.duration:.1f} ms)') for row in rows)
    _write_gif(robot, plan.joint_positions[[0, -1]], masses, scenes, path, size, frame_rate)


def animate_belt_cycle(robot, cycle, path, frames=FRAMES, size=480, frame_rate=FRAME_RATE):
    """
    Write a GIF of one simulated period of ``cycle``, its pick on a belt (planning/conveyor.py).

    From the gripper closing on an object riding the belt: the carry, the set-down at the
    place, the way back onto the next object, which the belt brings in meanwhile.  The
    robot on its compliant frame, if it has one (the base frame is drawn still), in its
    second period: the first starts riding from rest.
    """
    run = simulate_cycle(robot, cycle, frame=robot.frame, periods=2)
    stages = cycle.stages()
    com_path = np.vstack([stage.plan.com_positions for stage in stages if stage.plan is not None])
    grip = stages[0].plan
    velocity = grip.platform_velocities[0]
    release = next(stage.start for stage in stages if stage.name == 'dwell at place') + \
        cycle.dwell
    masses = PointMasses.of(robot, cycle.carry.payload)
    rows = np.round(np.linspace(0, len(run.t) - 1, frames)).astype(int)
    tool = forward_kinematics(robot, run.joint_positions)
    pick = grip.platform_positions[0]
    belt = pick + np.outer([-0.5, 0.5], BELT_LENGTH * velocity / np.linalg.norm(velocity))

    def scene(row):
        t = run.t[row]
        parts = robot_scene(robot, run.joint_positions[row], masses, com_path,
                            run.shaking_force[row])
        carried = tool[min(row, round(release / (run.t[1] - run.t[0])))]  # then at the place
        coming = pick + (t - cycle.cycle_time) * velocity  # the next object, on the belt
        return parts + [Part('belt', LINES, belt, (0.02, 0.0, 0.0), BELT_COLOUR),
                        objects_part([carried, coming])]

    scenes = ((scene(row), f'{cycle.row} on a belt at {np.linalg.norm(velocity):g} m/s: t = '
               f'{1e3 * run.t[row]:5.0f} ms (cycle {1e3 * cycle.cycle_time:.0f} ms)')
              for row in rows)
    _write_gif(robot, np.array([grip.joint_positions[0], cycle.carry.plan.joint_positions[-1]]),
               masses, scenes, path, size, frame_rate, belt)


def _write_gif(robot, ends, masses, scenes, path, size, frame_rate, extra=np.zeros((0, 3))):
    """
    Write the ``scenes`` ((parts, title) each) as a GIF.

    The camera frames the robot at the joint positions ``ends`` (2, 3) and the ``extra``
    points (K, 3).
    """
    from matplotlib.animation import PillowWriter  # matplotlib is slow to import
    from matplotlib.figure import Figure

    dpi = size / FIGURE_SIZE  # the drawing scales with the size, text and lines too
    figure = Figure(figsize=(FIGURE_SIZE, FIGURE_SIZE), dpi=dpi)
    axes = figure.add_axes((0.0, 0.0, 1.0, 0.9), projection='3d')
    _set_camera(axes, robot, ends, masses, extra)
    title = figure.text(0.5, 0.95, '', ha='center', va='center', fontsize='medium')
    label = figure.text(0.5, 0.03, '', ha='center', fontsize='small')
    artists = {}
    writer = PillowWriter(fps=frame_rate)
    with writer.saving(figure, str(path), dpi=dpi):
        for parts, text in scenes:
            for part in parts:
                if part.shape == TEXT:
                    label.set_text(part.text)
                else:
                    _draw(axes, artists, part)
            if not figure.legends:
                figure.legend(loc='lower left', bbox_to_anchor=(0.0, 0.06), fontsize='small',
                              frameon=False)
            title.set_text(text)
            writer.grab_frame()


def _draw(axes, artists, part):
    """Draw ``part``, or move what already draws it: one line per part."""
    points = part.points
    if part.shape == LINES:  # segments in pairs, apart
        gaps = np.full((len(points) // 2, 1, 3), np.nan)
        points = np.concatenate([points.reshape(-1, 2, 3), gaps], axis=1).reshape(-1, 3)
    elif part.shape == DISC:
        radius = part.scale[0] / 2.0
        points = points[0] + radius * np.c_[np.cos(CIRCLE), np.sin(CIRCLE), 0.0 * CIRCLE]
    elif part.shape == ARROW:  # the shaft, then the head as a cone's outline
        points = np.concatenate([points, _arrow_head(*points, part.scale)])
    if part.name not in artists:
        style = {'marker': 'o', 'linestyle': 'none',
                 'markersize': POINTS_PER_METRE * 2.0 * part.scale[0]} \
            if part.shape == SPHERE else {'linewidth': POINTS_PER_METRE * _width(part)}
        artists[part.name], = axes.plot(*points.T, color=part.colour, label=_legend(part),
                                        **style)
    else:
        artists[part.name].set_data_3d(*points.T)


def _width(part):
    """Line width of a part, m: a disc's edge is as thick as the disc."""
    return part.scale[2] if part.shape == DISC else part.scale[0]


def _arrow_head(tail, tip, scale):
    """Outline the arrow's head: two sides in a vertical plane, (4, 3), NaN first."""
    along = tip - tail
    length = float(np.linalg.norm(along))
    if length < 1e-9:
        return np.full((1, 3), np.nan)
    along /= length
    across = np.cross(along, [0.0, 0.0, 1.0])
    if np.linalg.norm(across) < 1e-9:
        across = np.array([1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    shrink = min(1.0, length / scale[2])  # a short arrow gets a small head
    base = tip - shrink * scale[2] * along
    return np.stack([[np.nan] * 3, base + shrink * scale[1] / 2.0 * across, tip,
                     base - shrink * scale[1] / 2.0 * across])


def _legend(part):
    return {'com_path': 'planned CoM path', 'com': 'CoM', 'objects': 'objects', 'belt': 'belt',
            'shaking_force': f'shaking force, 1 m per {1e-3 / FORCE_SCALE:g} kN'}.get(
                part.name, f'_{part.name}')


def _set_camera(axes, robot, joint_ends, masses, extra):
    """Fix the view, and one scale on the axes around the robot at two ends and ``extra``."""
    ends = np.concatenate([part.points for alpha in joint_ends
                           for part in robot_scene(robot, alpha, masses)
                           if part.shape != DISC])
    ends = np.vstack([ends, extra, robot.base_radius * np.c_[np.cos(CIRCLE), np.sin(CIRCLE),
                                                             0.0 * CIRCLE]])
    low, high = ends.min(axis=0) - MARGIN, ends.max(axis=0) + MARGIN
    for setter, limits in zip((axes.set_xlim, axes.set_ylim, axes.set_zlim), zip(low, high)):
        setter(*limits)
    axes.set_box_aspect(high - low, zoom=ZOOM)  # one scale on the three axes
    axes.view_init(elev=ELEVATION, azim=AZIMUTH)
    axes.set_axis_off()
