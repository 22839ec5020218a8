"""One list of plots, written as a Foxglove layout (JSON) and a PlotJuggler layout (XML) (no ROS).

The shipped files ``layouts/paper.foxglove.json`` and ``layouts/paper.plotjuggler.xml`` are this
module's output (``python -m sm_view.layouts --write DIR``; a test keeps them equal).
Series are message paths ``/topic.field[index]`` on the graph's topics: ``supervisor_state``'s
``position`` is ``f_sm, u, lambda_dot, sigma/<joint>...``, ``controller_state``'s is
``kinematic_controller.node.STATE_NAMES``.
"""

import argparse
import json
import os
import sys
from typing import NamedTuple, Tuple
from xml.sax.saxutils import quoteattr

N_JOINTS = 6
#: controller_state's position layout (kinematic_controller.node.STATE_NAMES, kept here so this module needs no ROS).
CONTROLLER_STATE = (['lambda', 'lambda_dot', 'f_dir', 'abs_det']
                    + [f'{c}_ref' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')]
                    + [f'e_{c}' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')])
#: supervisor_state's position layout for the PUMA's six joints.
SUPERVISOR_STATE = ['f_sm', 'u', 'lambda_dot'] + [f'sigma/joint_{i + 1}' for i in range(N_JOINTS)]


class Series(NamedTuple):
    topic: str     #: resolved topic name, e.g. '/supervisor_state'
    field: str     #: array field, e.g. 'position', or a scalar field such as 'data'
    index: int     #: element of the array field; -1 for a scalar field
    label: str     #: the JointState entry's name (``name[index]``), or a label for a scalar field

    @property
    def foxglove_path(self):
        return f'{self.topic}.{self.field}' + (f'[{self.index}]' if self.index >= 0 else '')

    @property
    def plotjuggler_name(self):
        """PlotJuggler names a JointState's series by the entry's name: ``/topic/<name>/<field>``."""
        if self.index >= 0:
            return f'{self.topic}/{self.label}/{self.field}'
        return f'{self.topic}/{self.field}'


class Plot(NamedTuple):
    title: str
    series: Tuple[Series, ...]


def _state(topic, names, wanted):
    return tuple(Series(topic, 'position', names.index(n), n) for n in wanted)


def _joints(topic, field):
    return tuple(Series(topic, field, i, f'joint_{i + 1}') for i in range(N_JOINTS))


PLOTS = (
    Plot('path speed lambda_dot (1/s)', (Series('/path_speed', 'data', -1, 'lambda_dot'),)
         + _state('/controller_state', CONTROLLER_STATE, ['lambda_dot'])),
    Plot('supervisor: f_SM and u (1)', _state('/supervisor_state', SUPERVISOR_STATE, ['f_sm', 'u'])),
    Plot('sigma = q_dot_ds - q_dot_d (rad/s)',
         _state('/supervisor_state', SUPERVISOR_STATE, SUPERVISOR_STATE[3:])),
    Plot('saturated joint speeds q_dot_ds (rad/s)', _joints('/joint_speed_saturated', 'velocity')),
    Plot('desired joint speeds q_dot_d (rad/s)', _joints('/joint_speed_desired', 'velocity')),
    Plot('path error e_p (m, rad)', _state('/controller_state', CONTROLLER_STATE, CONTROLLER_STATE[10:])),
    Plot('path parameter lambda and directionality factor f_dir',
         _state('/controller_state', CONTROLLER_STATE, ['lambda', 'f_dir'])),
)


#: The simulator's arm markers and the controller's reference path (puma_sim.node, kinematic_controller.node)
#: and their frame, shown in the Foxglove layout's 3D panel.
MARKER_TOPIC = '/robot_markers'
REFERENCE_MARKER_TOPIC = '/reference_markers'
MARKER_FRAME = 'base_shoulder'
ARM_PANEL = '3D!arm'


def topics(plots=PLOTS):
    """Every topic the layouts use."""
    return sorted({s.topic for p in plots for s in p.series} | {MARKER_TOPIC, REFERENCE_MARKER_TOPIC})


def _mosaic(ids, direction='column'):
    """A balanced Foxglove mosaic tree over panel ids."""
    if len(ids) == 1:
        return ids[0]
    half = len(ids) // 2
    other = 'row' if direction == 'column' else 'column'
    return {'first': _mosaic(ids[:half], other), 'second': _mosaic(ids[half:], other),
            'direction': direction, 'splitPercentage': round(100 * half / len(ids), 1)}


def foxglove_layout(plots=PLOTS):
    """The Foxglove layout (Plot panels against the log time) as a dict."""
    config, ids = {}, []
    for i, plot in enumerate(plots):
        panel_id = f'Plot!sm{i}'
        ids.append(panel_id)
        config[panel_id] = {
            'title': plot.title,
            'paths': [{'value': s.foxglove_path, 'enabled': True, 'timestampMethod': 'receiveTime',
                       'label': f'{s.topic[1:]} {s.label}'} for s in plot.series],
            'showXAxisLabels': True, 'showYAxisLabels': True, 'showLegend': True, 'legendDisplay': 'floating',
            'showPlotValuesInLegend': False, 'isSynced': True, 'xAxisVal': 'timestamp', 'sidebarDimension': 240,
        }
    # The arm as the simulator publishes it (robot_markers, frame base_shoulder), beside the plots.
    config[ARM_PANEL] = {'followTf': MARKER_FRAME, 'topics': {MARKER_TOPIC: {'visible': True}, REFERENCE_MARKER_TOPIC: {'visible': True}},
                         'layers': {'grid': {'layerId': 'foxglove.Grid', 'visible': True, 'frameLocked': True,
                                             'size': 2, 'divisions': 20}}}
    layout = {'first': ARM_PANEL, 'second': _mosaic(ids), 'direction': 'row', 'splitPercentage': 35}
    return {'configById': config, 'globalVariables': {}, 'userNodes': {}, 'linkedGlobalVariables': [],
            'playbackConfig': {'speed': 1}, 'layout': layout}


def plotjuggler_layout(plots=PLOTS):
    """The PlotJuggler layout (one tab, one plot per row) as XML text."""
    rows = []
    for plot in plots:
        curves = ''.join(f'\n        <curve name={quoteattr(s.plotjuggler_name)}/>' for s in plot.series)
        rows.append(f'      <DockArea name={quoteattr(plot.title)}>\n'
                    f'       <plot mode="TimeSeries" style="Lines">{curves}\n       </plot>\n      </DockArea>')
    body = '\n'.join(rows)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<root>\n <tabbed_widget name="Main Window" parent="main_window">\n'
            '  <Tab tab_name="sm-speed-supervisor" containers="1">\n   <Container>\n'
            f'    <DockSplitter orientation="-" count="{len(plots)}">\n{body}\n    </DockSplitter>\n'
            '   </Container>\n  </Tab>\n  <currentTabIndex index="0"/>\n </tabbed_widget>\n'
            ' <use_relative_time_offset enabled="1"/>\n</root>\n')


FILES = {'paper.foxglove.json': lambda: json.dumps(foxglove_layout(), indent=2) + '\n',
         'paper.plotjuggler.xml': plotjuggler_layout}


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m sm_view.layouts', description=__doc__.splitlines()[0])
    parser.add_argument('--write', metavar='DIR', required=True, help='write the layout files into DIR')
    args = parser.parse_args(argv)
    os.makedirs(args.write, exist_ok=True)
    for name, make in FILES.items():
        with open(os.path.join(args.write, name), 'w') as f:
            f.write(make())
    return 0


if __name__ == '__main__':
    sys.exit(main())
