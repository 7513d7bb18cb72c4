"""DC-motor position loop (docs/dcmotor.md): the supervisor against each controller alone.

    python examples/dcmotor_table.py                 # the Markdown table
    python examples/dcmotor_table.py --out docs      # and the figure docs/dcmotor.png

Only public tools: the gains are recomputed with ``control.lqr`` and checked against the numbers
written in examples/dcmotor.toml; the scenario file gives the system, the supervisor, x0, the
horizon and the options; each controller alone is the same system under ``FixedMode``.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import control as ct
import numpy as np

import supervisory as sv

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "dcmotor.toml"

TAU, KM, U_MAX = 0.5, 2.0, 12.0  # time constant [s], gain [rad/(V s)], input limit [V]
A = np.array([[0.0, 1.0], [0.0, -1.0 / TAU]])
B = np.array([[0.0], [KM / TAU]])
Q_GENTLE, Q_AGGRESSIVE, R = np.diag([4.0, 0.0]), np.diag([400.0, 0.0]), 1.0


def gains() -> dict[str, np.ndarray]:
    """The two LQR gains (u = -K x), computed with python-control."""
    return {"aggressive": ct.lqr(A, B, Q_AGGRESSIVE, R)[0], "gentle": ct.lqr(A, B, Q_GENTLE, R)[0]}


def check_file_gains() -> None:
    """The gains written in the scenario file are ct.lqr's (to 1e-9)."""
    table = tomllib.loads(SCENARIO.read_text())
    for mode, K in gains().items():
        written = np.array(table["system"]["modes"][mode]["K"])
        if not np.allclose(written, K, rtol=0.0, atol=1e-9):
            raise SystemExit(f"examples/dcmotor.toml: modes.{mode}.K = {written.tolist()} is not ct.lqr's {K.tolist()}")


def runs(t_eval=None) -> dict[str, sv.SimulationResult]:
    """The supervisor of the file and each controller alone, same x0, horizon and options."""
    built = sv.build_scenario(SCENARIO)
    (supervisor,) = built.supervisors.values()
    options = dict(built.options)
    if t_eval is not None:
        options["t_eval"] = t_eval
    out = {}
    for name, sup in [("supervisor", supervisor), ("gentle alone", sv.FixedMode("gentle")),
                      ("aggressive alone", sv.FixedMode("aggressive"))]:
        out[name] = sv.simulate(built.system, sup, built.x0, built.t_span, **options)
    return out


def control_signal(result: sv.SimulationResult) -> np.ndarray:
    """u = -K_mode x at each sample (the mode active at that sample)."""
    K = gains()
    return np.array([-(K[m] @ x)[0] for m, x in zip(result.mode, result.x)])


def peak_u_at_switches(result: sv.SimulationResult) -> float:
    """max |u| at the switch instants (new mode active): the run again, sampled at its switch times."""
    if not result.n_switches:
        return 0.0
    built = sv.build_scenario(SCENARIO)
    (supervisor,) = built.supervisors.values()
    again = sv.simulate(built.system, supervisor, built.x0, built.t_span,
                        **{**built.options, "t_eval": np.asarray(result.switches.t)})
    return float(np.max(np.abs(control_signal(again))))


def table(results) -> str:
    lines = ["| controller | peak \\|u\\| [V] (metric) | peak \\|u\\| incl. switch instants [V] | within \\|u\\| ≤ 12 V | settle (\\|θ\\| < 0.1 rad) [s] | J_u | switches |",
             "|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        m = r.metrics
        peak = max(m["peak_u"], peak_u_at_switches(r))
        lines.append(f"| {name} | {m['peak_u']:.3f} | {peak:.3f} | {'yes' if peak <= U_MAX else 'no'} | "
                     f"{m['settle_time']:.3f} | {m['J_u']:.3f} | {r.n_switches} |")
    sup = results["supervisor"]
    if sup.n_switches:
        lines.append("")
        lines.append(f"Supervisor: switch {sup.switches.from_mode[0]} → {sup.switches.to_mode[0]} at "
                     f"t = {sup.switches.t[0]:.6f} s (|θ| = {sup.switches.s[0]:.6f} rad).")
    return "\n".join(lines)


def figure(results, path: Path) -> Path:
    from supervisory.io.plotting import new_figure, save_png

    fig = new_figure(figsize=(8.0, 5.0))
    ax_y, ax_u = fig.subplots(2, 1, sharex=True)
    styles = {"supervisor": ("k", "-"), "gentle alone": ("tab:blue", "--"), "aggressive alone": ("tab:red", ":")}
    for name, r in results.items():
        color, ls = styles[name]
        ax_y.plot(r.t, np.abs(r.y[:, 0]) if r.y.ndim == 2 else np.abs(r.y), color=color, ls=ls, label=name)
        ax_u.plot(r.t, control_signal(r), color=color, ls=ls, label=name)
    sup = results["supervisor"]
    for t in sup.switches.t:
        ax_y.axvline(t, color="0.6", lw=0.8)
        ax_u.axvline(t, color="0.6", lw=0.8)
    ax_y.axhline(1.25, color="0.4", lw=0.6, ls="-.")
    ax_y.axhline(1.0, color="0.4", lw=0.6, ls="-.")
    ax_y.axhline(0.1, color="tab:green", lw=0.6)
    ax_y.set_yscale("log")
    ax_y.set_ylim(1e-3, 10.0)
    ax_y.set_ylabel("|θ| [rad]")
    ax_y.legend(loc="upper right", fontsize=8)
    ax_y.set_title("DC motor, x0 = (5 rad, 0): Δ_1 = 1.25, χ_0 = 1.0, settle level 0.1 (green)", fontsize=9)
    ax_u.axhline(U_MAX, color="0.4", lw=0.6, ls="-.")
    ax_u.axhline(-U_MAX, color="0.4", lw=0.6, ls="-.")
    ax_u.set_ylim(-30.0, 15.0)
    ax_u.set_ylabel("u [V] (clipped)")
    ax_u.set_xlabel("t [s]")
    ax_u.set_xlim(0.0, 2.5)
    return save_png(fig, path, dpi=90)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="directory for dcmotor.png")
    args = parser.parse_args(argv)
    check_file_gains()
    print(table(runs()))
    if args.out is not None:
        path = figure(runs(t_eval=np.linspace(0.0, 5.0, 2001)), args.out / "dcmotor.png")
        print(f"\nfigure: {path} ({path.stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
