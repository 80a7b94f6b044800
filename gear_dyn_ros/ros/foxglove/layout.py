"""The shipped Foxglove NVH dashboard, built with foxglove-sdk's layout classes.

Why generated: the panels name topics and message paths; building the JSON from
:data:`TOPICS` (one place to edit when topics change, as when the batched event and Poincare topics
replaced the per-event messages) keeps it valid against the SDK's layout schema.
``python -m gear_dyn_ros.ros.foxglove.layout [path]`` rewrites the file; the test suite checks
that the committed ``foxglove/gear_dyn_nvh.json`` is what this module builds.

Panels (tabs "Live" and "Control"): mesh deflection delta and mesh force F_n (~/mesh_state);
pinion and gear housing accelerations (~/pinion_accel, ~/gear_accel); the Poincare section
delta vs delta_dot (~/poincare, a PointCloud2 per chunk, in a 3D panel); the live housing-
acceleration spectrum (~/spectrum, rows sliced by constant indices); contact-event rates and
the regime from /diagnostics (a user script turns the string key/values of 'gear_dyn: dynamics'
into numbers); the node's diagnostics; the Parameters panel; start/stop recording buttons
(Services capability).
"""

from __future__ import annotations

import json
from pathlib import Path
import sys
from typing import Dict, Optional

import foxglove.layouts as fl

from ... import contract
from ...model import KIND_NAMES
from ...model.shafts import TACHO_KINDS
from ...sensors.levels import LEVELS
from . import spectrum as spectrum

# The rate plot shows contact events only: the tacho pulses (~1 kHz at omega_h = 1) would
# flatten it (the script still reads every rate).
CONTACT_KINDS = {k: v for k, v in KIND_NAMES.items() if k not in TACHO_KINDS}
NODE = contract.NODE
TOPICS: Dict[str, str] = {
    'mesh_state': f'{NODE}/mesh_state',
    'pinion_accel': f'{NODE}/pinion_accel',
    'gear_accel': f'{NODE}/gear_accel',
    'poincare': f'{NODE}/poincare',
    'vibration_levels': f'{NODE}/vibration_levels',
    'spectrum': f'{NODE}/spectrum',
    'diagnostics': '/diagnostics',
    'start_recording': f'{NODE}/start_recording',
    'stop_recording': f'{NODE}/stop_recording',
}
EVENTS_SCRIPT_TOPIC = '/foxglove_script/gear_dyn_events'
REGIME_PATH = ('{diag}.status[:]{{name=="gear_dyn: dynamics"}}.values[:]{{key=="regime"}}'
               '.value')
WINDOW_S = 2.0       # sliding window of the time plots [s of simulation time]
POINCARE_FRAME = 'gear_pair'
ACCEL_SENSORS = [f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz']
LEVELS_WINDOW_S = 60.0   # the levels plots' window [s of simulation time]: one point per 0.5 s


def _events_script(diagnostics: str) -> str:
    """TypeScript user script: the numbers of the 'gear_dyn: dynamics' status."""
    fields = ''.join(f'  {name}_per_s: number;\n' for name in KIND_NAMES.values())
    parse = ''.join(f'    {name}_per_s: num("{name}_per_s"),\n' for name in KIND_NAMES.values())
    return f'''// Contact-event rates and regime of gear_dyn as numbers for a Plot panel.
// /diagnostics carries them as strings in the status "gear_dyn: dynamics".
import {{ Input }} from "./types.ts";

type Output = {{
{fields}  regime_index: number;
  events_in_window: number;
}};

export const inputs = ["{diagnostics}"];
export const output = "{EVENTS_SCRIPT_TOPIC}";

const REGIMES = ["no impact", "single-sided impact", "double-sided impact"];

export default function script(event: Input<"{diagnostics}">): Output | undefined {{
  const dyn = event.message.status.find((s) => s.name === "gear_dyn: dynamics");
  if (dyn === undefined) {{
    return undefined;
  }}
  const values = new Map<string, string>();
  for (const kv of dyn.values) {{
    values.set(kv.key, kv.value);
  }}
  const num = (key: string): number => Number(values.get(key) ?? "NaN");
  return {{
{parse}    regime_index: REGIMES.indexOf(values.get("regime") ?? ""),
    events_in_window: num("events_in_window"),
  }};
}}
'''


def _time_plot(title: str, series, y_label: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=v, label=label, timestamp_method='headerStamp')
               for v, label in series],
        time_window_mode='sliding', following_view_width=WINDOW_S, y_axis_label=y_label,
        show_legend=True, legend_display='floating'))


def _accel_plot(title: str, topic: str) -> fl.PlotPanel:
    return _time_plot(title, [(f'{topic}.linear_acceleration.{a}', a) for a in 'xyz'],
                      'acceleration [m/s^2]')


def _spectrum_plot(title: str, topic: str, rows) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        x_axis_val='currentCustom',
        x_axis_path=fl.PlotXAxisPath(value=f'{topic}.data{spectrum.row_slice(0)}'),
        paths=[fl.PlotSeries(value=f'{topic}.data{spectrum.row_slice(r)}',
                             label=spectrum.ROWS[r], show_line=True) for r in rows],
        x_axis_label='frequency [Hz]', y_axis_label='amplitude [m/s^2]', show_legend=True,
        legend_display='floating'))


def _levels_plot(title: str, topic: str, level: str, unit: str) -> fl.PlotPanel:
    """One level of every accelerometer from ~/vibration_levels, by index of its name."""
    n = len(LEVELS)
    series = [(f'{topic}.position[{i * n + LEVELS.index(level)}]', sensor)
              for i, sensor in enumerate(ACCEL_SENSORS)]
    panel = _time_plot(title, series, unit)
    panel.config.following_view_width = LEVELS_WINDOW_S
    return panel


def _levels_tab(topic: str) -> fl.SplitContainer:
    plots = [('RMS velocity 10-1000 Hz', 'velocity_rms', 'm/s'),
             ('RMS acceleration', 'accel_rms', 'm/s^2'),
             ('kurtosis', 'kurtosis', '1'), ('envelope RMS', 'envelope_rms', 'm/s^2')]
    panels = [_levels_plot(title, topic, level, unit) for title, level, unit in plots]
    return fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=panels[0]), fl.SplitItem(content=panels[1])])),
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=panels[2]), fl.SplitItem(content=panels[3])]))])


def build(topics: Optional[Dict[str, str]] = None) -> fl.Layout:
    """The NVH dashboard for the given topic names (defaults: :data:`TOPICS`)."""
    t = dict(TOPICS, **(topics or {}))
    ms = t['mesh_state']
    delta = _time_plot('mesh deflection delta', [(f'{ms}.position[0]', 'delta [m]')], 'm')
    force = _time_plot('mesh force F_n', [(f'{ms}.effort[0]', 'F_n [N]')], 'N')
    # ~/poincare is one PointCloud2 per chunk: x = delta / b_c, y = delta_dot / (b_c omega_n)
    # (display units, the paper's section axes); the 3D panel keeps WINDOW_S of points,
    # coloured by section time, in the gear_pair frame (from /tf_static).
    section = fl.BaseRendererPointCloudTopicSettings(
        visible=True, point_size=4.0, decay_time=WINDOW_S, color_mode='colormap',
        color_field='t', color_map='turbo')
    poincare = fl.ThreeDeePanel(
        title='Poincare section (phi = 0 mod 2 pi), x: delta/b_c, y: delta_dot/(b_c omega_n)',
        config=fl.ThreeDeeConfig(follow_tf=POINCARE_FRAME, fixed_frame=POINCARE_FRAME,
                                 follow_mode='follow-pose', topics={t['poincare']: section}))
    rates = _time_plot('contact events per second of simulation time',
                       [(f'{EVENTS_SCRIPT_TOPIC}.{n}_per_s', n)
                        for n in CONTACT_KINDS.values()],
                       'events / s')
    for s in rates.config.paths:
        s.timestamp_method = 'receiveTime'
    regime = fl.StateTransitionsPanel(title='regime', config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value=REGIME_PATH.format(diag=t['diagnostics']),
                                         label='regime', timestamp_method='receiveTime')]))
    live = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=delta), fl.SplitItem(content=force)])),
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=_accel_plot('pinion body acceleration (low-passed)',
                                             t['pinion_accel'])),
            fl.SplitItem(content=_accel_plot('gear body acceleration (low-passed)',
                                             t['gear_accel']))])),
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=_spectrum_plot('pinion body acceleration spectrum',
                                                t['spectrum'], (1, 2, 3))),
            fl.SplitItem(content=_spectrum_plot('gear body acceleration spectrum',
                                                t['spectrum'], (4, 5, 6)))])),
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=poincare),
            fl.SplitItem(content=fl.SplitContainer(direction='column', items=[
                fl.SplitItem(proportion=2, content=rates),
                fl.SplitItem(proportion=1, content=regime)]))])),
    ])

    def button(name: str, label: str) -> fl.ServiceCallPanel:
        return fl.ServiceCallPanel(title=label, config=fl.ServiceCallConfig(
            service_name=t[name], request_payload='{}', button_text=label,
            editing_mode=False, timeout_seconds=30))

    control = fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=2, content=fl.ParametersPanel(title='gear_dyn parameters')),
        fl.SplitItem(content=fl.SplitContainer(direction='column', items=[
            fl.SplitItem(proportion=0.3, content=button('start_recording', 'start recording')),
            fl.SplitItem(proportion=0.3, content=button('stop_recording', 'stop recording')),
            fl.SplitItem(content=fl.DiagnosticsSummaryPanel(
                title='diagnostics', config=fl.DiagnosticsSummaryConfig(
                    topic_to_render=t['diagnostics'], sort_by_level=True)))]))])
    return fl.Layout(
        content=fl.TabContainer(tabs=[fl.TabItem(title='Live', content=live),
                                      fl.TabItem(title='Levels',
                                                 content=_levels_tab(t['vibration_levels'])),
                                      fl.TabItem(title='Control', content=control)]),
        user_scripts={'gear_dyn_events': fl.UserScript(
            name='gear_dyn events', source_code=_events_script(t['diagnostics']))})


def to_json(layout: fl.Layout) -> str:
    """Indented JSON text of a layout (stable, for the committed file)."""
    return json.dumps(json.loads(layout.to_json()), indent=2, sort_keys=True) + '\n'


def default_path() -> Path:
    """foxglove/gear_dyn_nvh.json of the source tree (run from the repository root)."""
    return Path.cwd() / 'foxglove' / 'gear_dyn_nvh.json'


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else default_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_json(build()))
    print(path)


if __name__ == '__main__':
    main()
