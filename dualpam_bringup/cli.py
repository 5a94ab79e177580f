"""The `dualpam` command: one entry point for people, with subcommands.

Each subcommand lives in the module that owns its work and exposes
``add_arguments(parser)`` and ``run(args) -> int``; this file only dispatches, importing a
subcommand's module when it is asked for, so ``dualpam --help`` stays fast.  Every subcommand
fails the same way: it raises `dualpam_drivers.errors.CommandError`, and the dispatcher prints
``dualpam SUBCOMMAND: error: <reason>`` on one line to stderr and exits with code 2, and so
does an option its parser cannot take (an unknown option, a value of the wrong form).  A
command line it cannot dispatch (an unknown subcommand, a group's word alone: ``dualpam
bench``) is one line ``dualpam: error: ...``, exit code 2; ``dualpam bench --help`` lists the
group's subcommands.  A Ctrl-C that arrives before a command installed its own signal
handling (while its modules load) ends it with one line and code 130, as a shell reports
SIGINT.
"""
import argparse
import importlib
import sys

from dualpam_drivers.errors import EXIT_USAGE, CommandError

#: Exit code of a command stopped by Ctrl-C: 128 + SIGINT.
EXIT_INTERRUPTED = 130

# name -> (module, one-line help).  Modules are imported only when their subcommand runs.
SUBCOMMANDS = {
    'main': ('dualpam_bringup.main_job',
             'the main job: a simulated closed-loop run, recorded and scored'),
    'characterize': ('dualpam_sim.experiments.characterize',
                     'hysteresis protocols (a), (b) on the plant; dead-zone widths, loop plots '
                     'and the trends of Sec. II-B'),
    'experiment paper': ('dualpam_sim.experiments.paper',
                         "the paper's protocol: 9 references x 3 methods x 5 repeats"),
    'experiment demo': ('dualpam_sim.experiments.demo',
                        'a demonstration reference played three times, the middle one scored'),
    'experiment gain-sweep': ('dualpam_sim.experiments.gain_sweep',
                              'the outer gain limit: PID with K_P(0) = k x 0.08 kPa/deg'),
    'experiment law-bounds': ('dualpam_sim.experiments.law_bounds',
                              "the bounded adaptive law against the paper's, side by side"),
    'calibrate': ('dualpam_sim.calibration.command',
                  "fit the twin's physics to metric tables or recorded runs"),
    'tune': ('dualpam_sim.tuning.command',
             "search the adaptive law's parameters on the twin (CMA-ES)"),
    'rig check': ('dualpam_bringup.rig_check',
                  'read every rig channel: volts and engineering units'),
    'rig': ('dualpam_bringup.rig_bringup', 'start the node graph on the real rig (disarmed)'),
    'sim': ('dualpam_bringup.sim_bringup', 'start the whole node graph on the simulated plant'),
    'node': ('dualpam_bringup.node_cli', "run one node, as 'ros2 run dualpam <exe>' does"),
    'score': ('dualpam_control.tools.score', 'score recorded bags: tables and plots'),
    'bench protocol': ('dualpam_bringup.bench.protocol',
                       "benchmark: the paper's protocol on the core"),
    'bench graph': ('dualpam_bringup.bench.graph', 'benchmark: the node graph in real time'),
    'bench record': ('dualpam_bringup.bench.record', 'benchmark: the recorder live and offline'),
    'bench rig': ('dualpam_bringup.bench.rig',
                  'benchmark: the hardware path on the fake board and the rig emulator'),
    'bench calibrate': ('dualpam_bringup.bench.calibrate',
                        'benchmark: calibration evaluations per second'),
}


def _listing(names) -> str:
    width = max(map(len, names))
    return '\n'.join(f'  {name:<{width}}  {SUBCOMMANDS[name][1]}' for name in names)


def _top_parser():
    parser = argparse.ArgumentParser(
        prog='dualpam',
        description='Adaptforward control of a dual-PAM soft bending actuator. '
                    "Run 'dualpam SUBCOMMAND --help' for a subcommand's options, units and "
                    'defaults.',
        epilog='subcommands:\n' + _listing(list(SUBCOMMANDS)),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    return parser


def _group(word: str) -> list:
    """The two-word subcommands that begin with `word` (``bench`` -> ``bench graph``, ...)."""
    return [name for name in SUBCOMMANDS if name.startswith(f'{word} ')]


def _resolve(argv: list) -> tuple:
    """``(name, rest)`` of a command line, the subcommand's name one or two words long.

    Raises
    ------
    CommandError
        For a group's word alone (``dualpam bench``) or an unknown subcommand.
    """
    name, rest = argv[0], argv[1:]
    if rest and f'{name} {rest[0]}' in SUBCOMMANDS:  # two-word subcommands: 'bench graph'
        return f'{name} {rest[0]}', rest[1:]
    if name in SUBCOMMANDS:
        return name, rest
    if name.startswith('-'):
        raise CommandError(f"unknown option '{name}' ('dualpam --help' lists the subcommands)")
    group = _group(name)
    if group and rest and not rest[0].startswith('-'):
        raise CommandError(f"unknown subcommand '{name} {rest[0]}' (choose from "
                           f"{', '.join(group)})")
    if group:
        raise CommandError(f"'dualpam {name}' needs a subcommand: {', '.join(group)}")
    raise CommandError(f"unknown subcommand '{name}' (choose from "
                       f"{', '.join(sorted(SUBCOMMANDS))})")


def main(argv=None):
    """Run ``dualpam SUBCOMMAND [ARGS]``; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ('-h', '--help'):
        _top_parser().print_help()
        return 0
    if argv[0] not in SUBCOMMANDS and argv[1:2] in (['-h'], ['--help']) and _group(argv[0]):
        print(f'usage: dualpam {argv[0]} SUBCOMMAND ...\n\nsubcommands:\n'
              f'{_listing(_group(argv[0]))}')
        return 0
    try:
        name, rest = _resolve(argv)
    except CommandError as exc:
        print(f'dualpam: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    try:
        return _run_subcommand(name, rest)
    except CommandError as exc:
        print(f'dualpam {name}: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:    # Ctrl-C before the command set up its own handling
        print(f'dualpam {name}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


class _Parser(argparse.ArgumentParser):
    """A subcommand's parser: an option it cannot parse is a `CommandError`, one line
    (``dualpam sim: error: argument --seed: ...``) like every other refusal, not argparse's
    usage text and exit."""

    def error(self, message):
        raise CommandError(message)


def _run_subcommand(name, rest):
    module_name, help_ = SUBCOMMANDS[name]
    module = importlib.import_module(module_name)
    parser = _Parser(
        prog=f'dualpam {name}', description=module.__doc__ or help_,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    module.add_arguments(parser)
    return int(module.run(parser.parse_args(rest)) or 0)


if __name__ == '__main__':
    sys.exit(main())
