"""Table 1 comparison and the paper's figures, from results and traces (no ROS)."""

import os

import numpy as np

from sm_speed_supervisor.supervisor import chattering_amplitude

from .scenarios import CASE_LABEL, TABLE1, paper_case

COORDINATES = ('x', 'y', 'z', 'alpha', 'beta', 'gamma')
#: Units of the workspace error components e_p = p_ref - p.
ERROR_UNITS = ('m', 'm', 'm', 'rad', 'rad', 'rad')
#: One colour and line style per case, the same in every figure.
COLORS = {1: 'tab:gray', 2: 'tab:orange', 3: 'tab:green', 4: 'tab:blue'}
STYLES = {1: ':', 2: '-.', 3: '--', 4: '-'}
#: Every figure is written in these formats (PNG to look at, SVG to print or edit).
FORMATS = ('png', 'svg')
#: Samples of the moving window that shows how often u = 1 (the sliding mode's duty).
U_WINDOW = 50


def table1_rows(results):
    """``[(key, case, ours, paper, relative_diff)]`` for every regular-scenario entry present."""
    rows = []
    by_case = {r['case']: r for r in results if r['scenario'] == 'regular'}
    for key, paper_values in TABLE1.items():
        for case, paper in enumerate(paper_values, start=1):
            ours = by_case[case]['rms'][key] if case in by_case else None
            if ours is not None:  # None: nothing measured
                rows.append((key, case, ours, paper, (ours - paper) / paper))
    return rows


def format_table1(results):
    """Table 1 with the paper's value beside ours and the relative difference."""
    rows = table1_rows(results)
    if not rows:
        return ''
    cases = sorted({case for _, case, *_ in rows})
    names = {'norm': 'RMS(||e_p||_2)', **{f'e{i}': f'RMS(e_p{i})' for i in range(1, 7)}}
    head = f'{"Table 1":<16}' + ''.join(f'| case {c}: ours   paper   diff   ' for c in cases)
    lines = [head, '-' * len(head)]
    for key in TABLE1:
        cells = [f'| {o:.4f}  {p:.4f}  {100 * d:+5.1f}%  ' for k, _, o, p, d in rows if k == key]
        lines.append(f'{names[key]:<16}' + ''.join(cells))
    worst = max(abs(d) for *_, d in rows)
    lines.append(f'largest relative difference: {100 * worst:.2f}% over {len(rows)} entries')
    return '\n'.join(lines)


def format_runs(results):
    """One line per run: timing and the overall error figures."""
    lines = [f'{"run":<16}{"completion (s)":>15}{"t_move (s)":>12}{"RMS ||e||":>11}{"final ||e||":>12}'
             f'{"max|qdot_ds|":>13}{"samples":>9}']
    def number(value, width, absent='n/a'):  # None: not measured (an incomplete sample)
        return f'{absent if value is None else f"{value:.4f}":>{width}}'

    for r in results:
        peaks = [v for v in r['max_abs_qdot_ds'] if v is not None]
        lines.append(f'{r["scenario"] + "-" + str(r["case"]):<16}'
                     f'{number(r["completion_time_s"], 15, "not reached")}{number(r["t_move_s"], 12, "never")}'
                     f'{number(r["rms"]["norm"], 11)}{number(r["final_error_norm"], 12)}'
                     f'{number(max(peaks) if peaks else None, 13)}{r["samples"]:>9}')
    return '\n'.join(lines)


def _figure(rows, cols, title, width=11.0, row_height=2.3):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    plt.rcParams['svg.fonttype'] = 'none'  # SVG text stays text: searchable and editable
    fig, axes = plt.subplots(rows, cols, figsize=(width, row_height * rows + 0.6), sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=11)
    return plt, fig, axes


def _save(plt, fig, out_dir, stem):
    """Write the figure once per :data:`FORMATS`; returns the paths."""
    fig.tight_layout()
    paths = []
    for ext in FORMATS:
        path = os.path.join(out_dir, f'{stem}.{ext}')
        fig.savefig(path, dpi=100)
        paths.append(path)
    plt.close(fig)
    return paths


def _plot_cases(ax, traces, cases, column, index=None, label=True):
    for c in cases:
        values = traces[c][column] if index is None else traces[c][column][:, index]
        ax.plot(traces[c]['t'], values, STYLES[c], color=COLORS[c], linewidth=1.0,
                label=f'case {c}: {CASE_LABEL[c]}' if label else None)


def _finish_axes(axes, legend_ax):
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('t (s)')
    legend_ax.legend(fontsize=7, loc='best')


def _config(configs, scenario, case):
    return (configs or {}).get(case) or paper_case(scenario, case)


def chattering_band(trace, config):
    """eq. (23)'s half-width per sample and joint, from the run alone: ``|q_dot_d / lambda_dot| a_f Ts lambda_dot_d``.

    ``q_dot_d / lambda_dot`` approximates the joint-space tangent ``J^-1 df/dlambda`` once the path
    error is small; where lambda_dot is below 5 % of lambda_dot_d the estimate is meaningless (NaN).
    """
    lambda_dot = trace['lambda_dot']
    moving = lambda_dot > 0.05 * config.lambda_dot
    tangent = np.full_like(trace['q_dot_d'], np.nan)
    tangent[moving] = trace['q_dot_d'][moving] / lambda_dot[moving, None]
    return chattering_amplitude(tangent, config.a_f, config.sample_time, config.lambda_dot)


def plot_scenario(scenario, traces, out_dir, configs=None):
    """Figures like the paper's (3-5 for ``regular``, 7-9 for ``singular``) and the supervisor's state.

    :param traces: ``{case: Trace}``
    :param configs: ``{case: CaseConfig}`` of the runs (default: the paper's)
    :returns: the written paths (each figure as PNG and SVG)
    """
    paths = []
    cases = sorted(traces)
    fig_no = {'regular': (3, 4, 5), 'singular': (7, 8, 9)}[scenario]

    plt, fig, axes = _figure(3, 2, f'{scenario} path: end-effector error e_p = p_ref - p (cf. Fig. {fig_no[0]})')
    for i, ax in enumerate(axes.flat):
        _plot_cases(ax, traces, cases, 'error', i)
        ax.set_ylabel(f'e_{COORDINATES[i]} ({ERROR_UNITS[i]})')
    _finish_axes(axes, axes[0, 0])
    paths += _save(plt, fig, out_dir, f'{scenario}_errors')

    plt, fig, axes = _figure(3, 2, f'{scenario} path: saturated joint speeds q_dot_ds and their limits '
                             f'(cf. Fig. {fig_no[1]})')
    for i, ax in enumerate(axes.flat):
        _plot_cases(ax, traces, cases, 'q_dot_ds', i)
        limit = max(_config(configs, scenario, c).q_dot_max for c in cases)
        ax.axhline(limit, color='k', linewidth=0.8, linestyle='--', label='joint speed limit' if i == 0 else None)
        ax.axhline(-limit, color='k', linewidth=0.8, linestyle='--')
        ax.set_ylim(-2.0 * limit, 2.0 * limit)  # case 1 is unbounded near singularities
        ax.set_ylabel(f'q_dot_{i + 1} (rad/s)')
    _finish_axes(axes, axes[0, 0])
    paths += _save(plt, fig, out_dir, f'{scenario}_joint_speeds')

    if scenario == 'singular':
        plt, fig, axes = _figure(3, 2, 'singular path: joint positions q (cf. Fig. 8)')
        for i, ax in enumerate(axes.flat):
            _plot_cases(ax, traces, cases, 'q', i)
            ax.set_ylabel(f'q_{i + 1} (rad)')
        _finish_axes(axes, axes[0, 0])
        paths += _save(plt, fig, out_dir, 'singular_joint_positions')

    plt, fig, axes = _figure(3, 1, f'{scenario} path: path speed, path parameter, directionality factor '
                             f'(cf. Fig. {fig_no[2]})', row_height=2.0)
    _plot_cases(axes[0, 0], traces, cases, 'lambda_dot')
    _plot_cases(axes[1, 0], traces, cases, 'lam', label=False)
    _plot_cases(axes[2, 0], traces, [c for c in cases if c in (3, 4)], 'f_dir', label=False)
    axes[0, 0].set_ylabel('lambda_dot (1/s)')
    axes[1, 0].set_ylabel('lambda (1)')
    axes[2, 0].set_ylabel('f_dir (1)')
    _finish_axes(axes, axes[0, 0])
    paths += _save(plt, fig, out_dir, f'{scenario}_path_speed')

    if 4 in traces:
        paths += plot_supervisor(scenario, traces[4], _config(configs, scenario, 4), out_dir)
    return paths


def plot_supervisor(scenario, trace, config, out_dir):
    """The supervisor's own state over time: f_SM (eq. 22), u (eq. 17) and sigma (eq. 18) within eq. (23)'s band."""
    n = trace.n_joints
    plt, fig, axes = _figure(2 + n, 1, f'{scenario} path, case 4: supervisor state f_SM, u and sigma = q_dot_ds - q_dot_d',
                             row_height=1.6)
    t = trace['t']
    axes[0, 0].plot(t, trace['f_sm'], color=COLORS[4], linewidth=1.0, label='f_SM = lambda_dot / lambda_dot_d')
    axes[0, 0].set_ylabel('f_SM (1)')
    axes[0, 0].set_ylim(-0.05, 1.05)
    axes[0, 0].legend(fontsize=7, loc='best')
    u = trace['u']
    window = min(U_WINDOW, u.size)
    # Over the measured samples of each window (NaN: not in the bag; none measured: a gap).
    measured = ~np.isnan(u)
    ones = np.convolve(np.where(measured, u, 0.0), np.ones(window), mode='same')
    counts = np.convolve(measured.astype(float), np.ones(window), mode='same')
    with np.errstate(invalid='ignore', divide='ignore'):
        duty = np.where(counts > 0, ones / counts, np.nan)
    axes[1, 0].plot(t, duty, color=COLORS[4], linewidth=1.0, label=f'share of u = 1 over {window} samples')
    axes[1, 0].set_ylabel('u (1)')
    axes[1, 0].set_ylim(-0.05, 1.05)
    axes[1, 0].legend(fontsize=7, loc='best')
    sigma = trace['q_dot_ds'] - trace['q_dot_d']
    band = chattering_band(trace, config)
    moving = np.flatnonzero(trace['lambda_dot'] > 0.0)
    after = slice(moving[0], None) if moving.size else slice(0, 0)
    for i in range(n):
        ax = axes[2 + i, 0]
        ax.plot(t, sigma[:, i], color=COLORS[4], linewidth=0.8, label='sigma')
        ax.fill_between(t, -band[:, i], band[:, i], color='k', alpha=0.15, linewidth=0,
                        label='eq. (23) band' if i == 0 else None)
        # The y range shows the sliding phase; the reaching phase before the first motion is far larger.
        peak = np.nanmax(np.concatenate([np.abs(sigma[after, i]), band[after, i], [1e-6]]))
        ax.set_ylim(-1.5 * peak, 1.5 * peak)
        ax.set_ylabel(f'sigma_{i + 1} (rad/s)', fontsize=8)
    axes[2, 0].legend(fontsize=7, loc='best', title='y range: after the first motion', title_fontsize=7)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel('t (s)')
    return _save(plt, fig, out_dir, f'{scenario}_supervisor')
