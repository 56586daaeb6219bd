"""The ``tmav`` console command. It lives on the top floor (``agents``), the one place that may
import everything: the simulator, the envs, the agents and the benchmarks.

    tmav reproduce [--out DIR] [--json] [--attitude geometric|ideal] [--config FILE]
    tmav bench | train | evaluate | replay ...   (arguments are passed on to their modules)

Imports are lazy so that ``tmav --help`` does not load numpy, numba or matplotlib.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence
from pathlib import Path

# subcommand -> (module, function, what it does). Each function gets the list of the remaining
# command-line strings (everything after the subcommand) and returns an exit code or None.
DELEGATED = {
    "bench": ("benchmarks.speed", "main", "speed benchmarks of the simulator and the envs"),
    "train": ("agents.train_ppo", "cli", "train a PPO agent"),
    "evaluate": ("agents.evaluate", "cli", "evaluate agents against the paper's controller"),
    "replay": ("agents.replay", "cli", "replay episodes in Rerun"),
    "sweep": ("agents.sweep", "cli", "train seeds x configs on Ray and gather the results"),
}


# subcommand -> the kernel it runs first (source file under the tmav_gym package, function). numba writes a
# cache index for it once it has compiled it on this machine; without one, the command is about
# to compile for minutes, which a first run should say instead of looking hung.
ENTRY_KERNELS = {"reproduce": ("sim.py", "run_baseline")} | {
    name: ("envs/_kernels.py", "step_block") for name in ("bench", "train", "evaluate", "replay")}
FIRST_COMPILE_NOTICE = ("tmav: first run on this machine: numba compiles the simulator's kernels now "
                        "(a few minutes; later runs load them from its cache)")


def kernels_compiled(command: str) -> bool:
    """Whether numba's cache holds the entry kernel of ``command`` (commands without one: True).
    Looks where numba caches: ``NUMBA_CACHE_DIR`` when set, else beside the source, else the
    user-wide cache of a read-only install."""
    if command not in ENTRY_KERNELS:
        return True
    source, function = ENTRY_KERNELS[command]
    # the package's folder, found without importing it (its import loads numba)
    path = Path(importlib.util.find_spec("tmav_gym").origin).resolve().parent / source
    pattern = f"{path.stem}.{function}-*.nbi"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return next(Path(os.environ["NUMBA_CACHE_DIR"]).rglob(pattern), None) is not None
    if next((path.parent / "__pycache__").glob(pattern), None) is not None:
        return True
    # numba's own lookup of its user-wide cache (it follows XDG_CACHE_HOME), only when needed:
    # importing numba takes about 0.4 s
    from numba.misc.appdirs import AppDirs

    user_wide = Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    return user_wide.is_dir() and next(user_wide.rglob(pattern), None) is not None


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from exc
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tmav",
        description="Tethered octocopter hovering in wind: the paper's runs, benchmarks, agents, replay.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    rp = sub.add_parser(
        "reproduce",
        help="the paper's Section 4 runs (Fig. 4, Fig. 5) and its claims",
        description="Run the 8 cases (free/tethered x 3, 5, 7, 9 m/s sinusoidal X wind at 0.5 Hz, "
        "[0,0,0] -> [0,0,10] m, 10 s at 2 ms), the Fig. 5 tether shapes, check the paper's claims "
        "and write the figures.",
    )
    rp.add_argument("--out", default="out/reproduce", metavar="DIR",
                    help="directory for the PNG figures (default: out/reproduce)")
    rp.add_argument("--json", action="store_true", help="print only JSON on stdout")
    rp.add_argument("--attitude", choices=("geometric", "ideal"), default=None,
                    help="attitude loop (default: the config's, geometric for the paper's defaults)")
    rp.add_argument("--config", metavar="FILE", default=None,
                    help="TOML config (e.g. configs/paper.toml); default: the paper's values, accurate integrator")
    rp.add_argument("--fast", action="store_true",
                    help="the fast default 2 ms integrator instead of the accurate one (not converged in the tethered hover)")
    rp.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                    help="seconds per case (default 10, the paper's; shorter runs are for quick checks)")
    rp.add_argument("--hover-start", type=float, default=None, metavar="S",
                    help="start of the hover window in s (default 6); the window ends with the run")
    rp.add_argument("--fig5-settle", type=_positive_float, default=None, metavar="S",
                    help="seconds of constant wind before the Fig. 5 shapes are taken (default 30)")
    rp.set_defaults(func=_cmd_reproduce)

    for name, (module, func, what) in DELEGATED.items():
        sp = sub.add_parser(name, help=f"{what} ({module}.{func})", add_help=False,
                            description=f"{what}; the arguments go to {module}.{func}.")
        sp.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        sp.set_defaults(func=lambda a, _name=name: _delegate(_name, a.args))
    return parser


def _delegate(name: str, rest: Sequence[str]) -> int:
    """Import the module of a delegated subcommand and call its function with ``rest``."""
    module_name, func_name, _ = DELEGATED[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if module_name == missing or module_name.startswith(missing + "."):
            print(f"tmav {name}: not available yet: module {module_name!r} is missing "
                  f"(this command runs {module_name}.{func_name}).", file=sys.stderr)
        else:
            print(f"tmav {name}: {module_name} needs {missing!r}, which is not installed ({exc}). "
                  f"Try: pip install -e '.[train,replay]'", file=sys.stderr)
        return 2
    func = getattr(module, func_name, None)
    if not callable(func):
        print(f"tmav {name}: module {module_name!r} has no function {func_name!r} yet.", file=sys.stderr)
        return 2
    code = func(list(rest))
    return int(code) if isinstance(code, (int, bool)) else 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import json

    from tmav_gym import scenarios
    from tmav_gym.config import ConfigError, SimConfig, load_config

    base = SimConfig() if args.fast else None
    if args.config is not None:
        try:
            base = load_config(args.config)
        except (ConfigError, OSError) as exc:
            print(f"tmav reproduce: {exc}", file=sys.stderr)
            return 2
    duration = args.duration if args.duration is not None else scenarios.DURATION
    hover_start = args.hover_start if args.hover_start is not None else scenarios.HOVER_WINDOW[0]
    if not 0.0 <= hover_start < duration:
        print(f"tmav reproduce: --hover-start {hover_start} must be in [0, {duration}) s", file=sys.stderr)
        return 2
    kwargs = {}
    if args.fig5_settle is not None:
        kwargs["fig5_settle"] = args.fig5_settle
    rep = scenarios.reproduce(args.out, attitude=args.attitude, config=base, duration=duration,
                              hover_window=(hover_start, duration), **kwargs)
    if args.json:
        print(json.dumps(rep.to_dict()))
    else:
        print(scenarios.format_table(rep))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and not {"-h", "--help"} & set(argv) and not kernels_compiled(argv[0]):
        print(FIRST_COMPILE_NOTICE, file=sys.stderr)
    if argv and argv[0] in DELEGATED:
        # everything after a delegated subcommand (options included) belongs to its module
        return _delegate(argv[0], argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
