"""``sm_analyze BAG...``: results.json, the Table 1 comparison, the figures and each run's .npz from MCAP bags alone.

A sample with a value not in the bag (a lost message) is never filled in: sm_analyze names the
topics and samples and exits 3, or with --allow-incomplete analyses the run with NaN there
(counted in results.json's incomplete_samples, one warning line). Exit status: 0 done, 1 an
unreadable or damaged bag, or one holding fewer messages on a topic than its metadata.yaml or MCAP
summary says (one line naming the topic, both counts and the storage), 2 bad usage, 3 incomplete samples.
"""

import argparse
import os
import sys

from sm_bag import BagError, count_messages
from ..experiments.bag_analysis import EXIT_INCOMPLETE, describe_incomplete, run_config, trace_from_bag
from ..experiments.paper import write_report
from ..experiments.trace import summarize
from sm_bag.cli import checks


def _error(message):
    print(f'sm_analyze: error: {" ".join(str(message).split())}', file=sys.stderr)
    return 1


def main(argv=None):
    parser = argparse.ArgumentParser(prog='sm_analyze', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog='A bag left by a killed recorder (truncated) must be '
                                            'repaired with sm_bag_recover first.')
    parser.add_argument('bags', nargs='+', metavar='BAG', help='bag directory or .mcap file recorded by sm_paper')
    parser.add_argument('--out', default='out/analysis', help='output directory (default: %(default)s)')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    parser.add_argument('--allow-incomplete', action='store_true',
                        help='analyse runs with samples missing from the bag: NaN there (in the .npz), counted in '
                             'results.json (incomplete_samples); without it such a bag exits with status 3')
    checks.add_ignore_crc(parser)
    args = parser.parse_args(argv)
    results, traces, configs = [], {}, {}
    for bag in args.bags:
        try:
            if not checks.check('sm_analyze', bag, args.ignore_crc):
                return 1
            if not checks.check_counts('sm_analyze', bag, count_messages(bag, check_crcs=not args.ignore_crc)):
                return 1
            config = run_config(bag)
            trace = trace_from_bag(bag, config, check_crcs=not args.ignore_crc)
        except BagError as exc:
            return _error(exc)
        except OSError as exc:
            return _error(f'{bag}: {exc.strerror or exc}')
        if trace.partial:
            dropped = (f'; its incomplete last sample{"s" if trace.dropped_last > 1 else ""} '
                       f'({trace.dropped_last}) dropped' if trace.dropped_last else '')
            print(f'sm_analyze: note: {bag}: recovered from a damaged bag, a partial run of '
                  f'{len(trace)} samples (t = 0 .. {trace["t"][-1]:.3f} s){dropped}', file=sys.stderr)
        incomplete = describe_incomplete(trace)
        if incomplete and not args.allow_incomplete:
            print(f'sm_analyze: error: {bag}: {incomplete}: not in the bag; --allow-incomplete analyses them '
                  'as NaN', file=sys.stderr)
            return EXIT_INCOMPLETE
        if incomplete:
            print(f'sm_analyze: warning: {bag}: {incomplete}: NaN in the .npz, counted in results.json',
                  file=sys.stderr)
        summary = summarize(trace, config)
        summary['bag'] = bag
        results.append(summary)
        traces.setdefault(config.scenario, {})[config.case] = trace
        configs.setdefault(config.scenario, {})[config.case] = config
    try:
        os.makedirs(args.out, exist_ok=True)
        for scenario, by_case in traces.items():
            for case, trace in by_case.items():
                trace.save_npz(os.path.join(args.out, f'{configs[scenario][case].name}.npz'))
        write_report(results, traces, args.out, plots=not args.no_plots, configs=configs)
    except OSError as exc:
        return _error(f'cannot write {args.out}: {exc.strerror or exc}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
