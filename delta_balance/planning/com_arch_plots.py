"""
The figure of com_arch (doc/cycles.md): the tool's and the CoM's paths in the x-z plane.

The standard cycle's carry arch on the robot's frame at a budget, by com_arch (the CoM free
in the corridor), by the blended arch (toppra on the gate path with rounded corners) and by
com_shaped (three straight CoM segments), with the corridor drawn: the columns above the
pick and the place and the floor between the two lift points.
"""

from delta_balance.planning.arch import make_arch
from delta_balance.planning.com_arch import arch_corridor
from delta_balance.planning.pick_place import (CLEARANCE, LIFT, OBJECT_MASS, plan_arch,
                                               standard_cycle)
import numpy as np

ROWS = ('com_arch', 'blended', 'com_shaped')


def arch_paths(robot, budget=1000.0, clearance=CLEARANCE, rows=ROWS):
    """
    Return the carry arch of each row: {'corridor', 'plans' (row -> joined Plan)}.

    Each row plans the standard cycle's carry with OBJECT_MASS over LIFT, from rest, within
    ``budget`` N as plan_arch plans it.
    """
    arch = make_arch(robot, *standard_cycle(robot), LIFT)
    return {'corridor': arch_corridor(arch, clearance),
            'plans': {row: plan_arch(robot, arch, OBJECT_MASS, budget, row,
                                     clearance=clearance).plan for row in rows}}


def plot_arch_paths(paths, filename):
    """Write the figure of :func:`arch_paths` to ``filename`` (PNG): tool above, CoM below."""
    from matplotlib.figure import Figure  # matplotlib is slow to import; only when plotting

    corridor = paths['corridor']
    figure = Figure(figsize=(8.0, 7.0), layout='constrained')
    axis, com_axis = figure.subplots(2, 1)
    top = 1e3 * max(plan.platform_positions[:, 2].max() for plan in paths['plans'].values()) + 5.0
    for centre in (corridor.pick, corridor.place):
        for side in (-1.0, 1.0):
            axis.plot(1e3 * (centre[0] + side * corridor.clearance) * np.ones(2),
                      [1e3 * centre[2], top], color='0.4', linewidth=0.8)
        axis.plot(1e3 * (centre[0] + np.array([-1.0, 1.0]) * corridor.clearance),
                  1e3 * centre[2] * np.ones(2), color='0.4', linewidth=0.8)
    lift = corridor.corners[1:3]
    axis.plot(1e3 * lift[:, 0], 1e3 * lift[:, 2], color='0.4', linewidth=0.8,
              label='corridor: columns and floor')
    axis.plot(1e3 * corridor.corners[:, 0], 1e3 * corridor.corners[:, 2], color='0.7',
              linestyle=':', label='gate path')
    for colour, (row, plan) in zip(('C0', 'C1', 'C2'), paths['plans'].items()):
        axis.plot(1e3 * plan.platform_positions[:, 0], 1e3 * plan.platform_positions[:, 2],
                  color=colour, label=f'{row} tool, {plan.duration:.4f} s')
        com_axis.plot(1e3 * plan.com_positions[:, 0], 1e3 * plan.com_positions[:, 2],
                      color=colour, label=f'{row} CoM')
    axis.set_ylim(1e3 * min(corridor.pick[2], corridor.place[2]) - 5.0, top)
    axis.set_ylabel('tool z, mm')
    com_axis.set_ylabel('CoM z, mm (the CoM rides above the tool)')
    for panel in (axis, com_axis):
        panel.set_xlabel('x, mm')
        panel.grid(True, alpha=0.3)
        panel.legend(fontsize='small', loc='center')
    figure.savefig(filename, dpi=120)
