"""Integrator accuracy against a Radau reference of the same model (``tmav_gym.reference.radau``:
the cases, the reference run and the comparison are described there).

    python -m benchmarks.accuracy            # all cases, fixed and accurate integrators, convergence
    python -m benchmarks.accuracy --quick    # 2 s instead of 10 s
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from tmav_gym.reference.radau import CASES, Run, compare, meets, reference_run, scheme_run


def cached_reference(case: str, t_end: float, cache: str | None) -> Run:
    """``reference_run``, kept as .npz under ``cache`` (the reference takes about a minute per case)."""
    if cache is None:
        return reference_run(case, t_end)
    from pathlib import Path

    path = Path(cache) / f"reference_{case}_{t_end:g}s.npz"
    if path.exists():
        d = np.load(path)
        return Run(d["times"], d["positions"], d["tension"], d["impulse"], float(d["seconds"]))
    ref = reference_run(case, t_end)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, times=ref.times, positions=ref.positions, tension=ref.tension, impulse=ref.impulse, seconds=ref.seconds)
    return ref


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true", help="2 s runs")
    ap.add_argument("--cases", nargs="*", default=list(CASES))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cache", help="directory to keep reference runs in between invocations")
    args = ap.parse_args(argv)
    t_end = 2.0 if args.quick else args.seconds
    out = {}
    for case in args.cases:
        ref = cached_reference(case, t_end, args.cache)
        rows = {}
        for label, integ, h in (
            ("fixed 2 ms", "fixed", 2e-3),
            ("fixed 1 ms", "fixed", 1e-3),
            ("fixed 0.5 ms", "fixed", 5e-4),
            ("fixed 0.25 ms", "fixed", 2.5e-4),
            ("fixed 0.125 ms", "fixed", 1.25e-4),
            ("fixed 0.0625 ms", "fixed", 6.25e-5),
            ("fixed 0.03125 ms", "fixed", 3.125e-5),
            ("accurate 2 ms", "accurate", 2e-3),
        ):
            rows[label] = compare(scheme_run(case, t_end, integ, h), ref)
            rows[label]["meets_bar"] = meets(case, rows[label])
        out[case] = {"reference_wall_s": ref.seconds, "rows": rows}
        if not args.json:
            print(f"\n{case}: target {CASES[case]}, {t_end:g} s, reference Radau rtol 1e-8 ({ref.seconds:.1f} s wall)")
            print(f"  {'scheme':<16}{'max |dr| mm':>12}{'tension RMS %':>15}{'F(20ms) RMS %':>15}{'sub/2ms':>9}{'wall s':>8}  bar")
            for label, r in rows.items():
                print(
                    f"  {label:<16}{r['max_position_error_mm']:>12.4f}{r['tension_rms_error_pct']:>15.3f}"
                    f"{r['force_20ms_rms_error_pct']:>15.3f}{r['substeps_per_2ms']:>9.2f}{r['wall_s']:>8.2f}  "
                    f"{'meets' if r['meets_bar'] else 'misses'}"
                )
    if args.json:
        print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
