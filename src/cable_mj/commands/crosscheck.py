"""``cable-mj crosscheck``: print how closely MuJoCo, the twin and Eqn 1 agree."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "crosscheck",
        help="MuJoCo vs the analytic twin vs the paper's Eqn 1, and the affine vs the dcmotor actuator: worst errors",
    )
    p.set_defaults(func=run)


def _sci(value) -> str:
    return "—" if value is None else f"{value:.1e}"


def run(args) -> int:
    from cable_mj.reports.crosscheck import (
        report,  # builds MuJoCo models: imported when the command runs, not for --help
    )

    print(
        "layout       states  slack  taut  acc twin-vs-mujoco  acc eqn1-vs-mujoco  2 s trajectories (m)"
        "  affine-vs-dcmotor"
    )
    for r in report():
        print(
            f"{r['layout']:<12} {r['states']:>6} {r['slack']:>6} {r['taut']:>5} {_sci(r['twin_vs_mujoco']):>20} "
            f"{_sci(r['eqn1_vs_mujoco']):>19} {_sci(r['trajectory_m']):>21} {_sci(r['affine_vs_dcmotor']):>18}"
        )
    return 0
