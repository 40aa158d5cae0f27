"""The fault scorecard (issue 23): what each decentralised method survives while it runs.

Every decentralised method at each team size on the test targets, unperturbed and under each
standard perturbation of :mod:`cable_mj.envs.perturbations` (drawn per episode from its seed, the
same for every method): strict successes and the recovery time (from the fault to the start of
the final stretch within 2 cm), beside the centralised oracle's row, which shows what the
physics allows (the oracle plans once, at the start, and does not replan after a fault: its row
is what a plan that ignores the fault gets, not a bound). Then the mixed-team matrix: every
ordered pair of methods in a 5-robot team, robots 0-2 on the row's method and 3-4 on the
column's, unperturbed at the paper's point.

Every method runs in one batch per team size (a :class:`~cable_mj.methods.team.MixedTeam` with one
team per episode) on the twin. Alone: ``cable-mj faults --out DIR`` (or ``python -m
cable_mj.reports.faults``; ``faults.md`` and ``faults.json``).
"""

from __future__ import annotations

import numpy as np

from cable_mj import methods
from cable_mj.envs.perturbations import FAULT_SEED, PERTURBATIONS, Faults, draw_faults
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import scenario_set
from cable_mj.methods import load_policy
from cable_mj.methods.team import MixedTeam
from cable_mj.physics.params import CableParams

#: The shipped decentralised reach methods the card scores and pairs.
#: Every decentralised method of the registry that ladders (the qlearn file's greedy tables are a view of
#: it), but the bound: it is briefed on the physics and knows no faults.
METHODS = methods.names(kind=methods.DECENTRALISED, ladder=True, reference=False)
#: The rows of the card: unperturbed, then each perturbation.
CONDITIONS = ("none", *PERTURBATIONS)
#: The perturbation the figure and the video show.
SHOWN = "motor-fails"
#: The team of the mixed-team matrix and how it is split (robots 0..SPLIT-1 on the row's method).
MIXED_N, SPLIT = 5, 3


def condition_faults(params: CableParams, count: int, seed: int = FAULT_SEED) -> Faults:
    """The episodes of every condition, one block of ``count`` after another."""
    return Faults.concat(
        [
            Faults.none(count, params.n_robots) if c == "none" else draw_faults(c, params, count, seed)
            for c in CONDITIONS
        ]
    )


def _row(method: str, n: int, condition: str, success, recovery) -> dict:
    recovered = np.isfinite(recovery)
    return {
        "method": method,
        "n_robots": n,
        "condition": condition,
        "n": int(len(success)),
        "successes": int(success.sum()),
        "recovered": int(recovered.sum()) if condition != "none" else None,
        "mean_recovery_s": float(recovery[recovered].mean()) if condition != "none" and recovered.any() else None,
        "max_recovery_s": float(recovery[recovered].max()) if condition != "none" and recovered.any() else None,
    }


def _batch(params: CableParams, methods, per_row: np.ndarray, targets, faults: Faults):
    """Episodes of one batch whose row b runs the team ``per_row[b]`` (indices into ``methods``)."""
    policies = [load_policy(m, params) for m in methods]
    return run_episodes(params, MixedTeam(policies, per_row), targets, backend="twin", faults=faults)


def scorecard(teams=(3, 5), methods=METHODS, n_test: int = 100, seed: int = FAULT_SEED) -> list[dict]:
    """One row per (method, team size, condition), the oracle's last for each team size."""
    rows = []
    for n in teams:
        params = CableParams(n_robots=n)
        targets = np.tile(scenario_set(params, "test", n_test), (len(CONDITIONS), 1))
        faults = condition_faults(params, n_test, seed)
        m = len(methods)
        per_row = np.repeat(np.arange(m), len(targets))[:, None].repeat(n, axis=1)
        ep = _batch(params, methods, per_row, np.tile(targets, (m, 1)), Faults.concat([faults] * m))
        oracle = run_episodes(params, load_policy("oracle", params), targets, backend="twin", faults=faults)
        for k, method in enumerate(methods + ("oracle",)):
            source, offset = (oracle, 0) if method == "oracle" else (ep, k * len(targets))
            for c, condition in enumerate(CONDITIONS):
                sel = slice(offset + c * n_test, offset + (c + 1) * n_test)
                assert source.recovery_s is not None  # run with faults: recorded
                rows.append(_row(method, n, condition, source.success[sel], source.recovery_s[sel]))
    return rows


def mixed_matrix(methods=METHODS, n_test: int = 100) -> list[dict]:
    """Successes of every ordered pair (row method on robots 0..SPLIT-1, column method on the rest)."""
    params = CableParams(n_robots=MIXED_N)
    pairs = [(a, b) for a in range(len(methods)) for b in range(len(methods)) if a != b]
    team = np.array([[a] * SPLIT + [b] * (MIXED_N - SPLIT) for a, b in pairs])
    targets = scenario_set(params, "test", n_test)
    ep = _batch(
        params,
        methods,
        np.repeat(team, n_test, axis=0),
        np.tile(targets, (len(pairs), 1)),
        Faults.none(len(pairs) * n_test, MIXED_N),
    )
    return [
        {
            "three": methods[a],
            "two": methods[b],
            "n_robots": MIXED_N,
            "n": n_test,
            "successes": int(ep.success[k * n_test : (k + 1) * n_test].sum()),
            "broken": int(ep.broken[k * n_test : (k + 1) * n_test].sum()),
        }
        for k, (a, b) in enumerate(pairs)
    ]


def best_and_worst(rows: list[dict], condition: str = SHOWN, n: int = 5) -> tuple[str, str]:
    """The decentralised methods with the most and the fewest successes under ``condition`` (a tie: the
    last listed of the best, the first of the worst, so two methods are shown whenever there are two)."""
    scored = sorted(
        (r for r in rows if r["condition"] == condition and r["n_robots"] == n and r["method"] != "oracle"),
        key=lambda r: r["successes"],
    )
    return scored[-1]["method"], scored[0]["method"]


def study_part(config, bar) -> dict:
    """The study's part: the card on ``config.scorecard_teams`` and the mixed-team matrix, on the test targets."""
    card = scorecard(config.scorecard_teams, config.scorecard_methods, config.n_test)
    bar.update()
    matrix = mixed_matrix(config.mixed_methods, config.n_test) if len(config.mixed_methods) > 1 else []
    bar.update()
    return {"card": card, "matrix": matrix}


def shown_episode(card: list[dict], n_test: int, n: int):
    """What the figure and the video show: the best and the worst method under :data:`SHOWN` at N = ``n``,
    their recorded episodes of the test targets under its draws, and the episode shown (the
    first the worst fails and the best holds, else the first)."""
    best, worst = best_and_worst(card, SHOWN, n)
    params = CableParams(n_robots=n)
    targets, faults = scenario_set(params, "test", n_test), draw_faults(SHOWN, params, n_test)
    runs = [
        run_episodes(params, load_policy(m, params), targets, backend="twin", faults=faults, record=True)
        for m in (best, worst)
    ]
    differ = np.flatnonzero(runs[0].success & ~runs[1].success)
    b = int(differ[0]) if len(differ) else 0
    return params, (best, worst), runs, b, faults.take([b])


def write_media(out, config, results: dict, label=lambda m: m) -> None:
    """``fig_fault_path.png`` (the object's path through the fault, best and worst method) and,
    when the study films, ``fault_<method><n>.mp4`` (the best method through the same failure, MuJoCo)."""
    from cable_mj.reports.plots import episode, episode_figure

    n = max(config.scorecard_teams)
    params, methods, runs, b, fault = shown_episode(results["card"], config.n_test, n)
    at = float(fault.onset[0] * params.control_period)
    fig = episode_figure([episode(r.trajectories, b) for r in runs], [label(m) for m in methods], params)
    for ax in fig.axes:
        if ax.get_xlabel().startswith("time"):
            ax.axvline(at, color="k", ls=":", lw=1.0)
    fig.suptitle(f"{SHOWN}: robot {int(np.argmin(fault.motor_off[0]))} at {at:.2f} s (test episode {b})")
    fig.savefig(out / "fig_fault_path.png", dpi=80)
    if config.video_teams:
        from cable_mj.reports.render import render_video, simulate

        target = scenario_set(params, "test", config.n_test)[b]
        traj = simulate(params, load_policy(methods[0], params), target, backend="twin", faults=fault)
        render_video(
            params,
            traj,
            out / f"fault_{methods[0]}{n}.mp4",
            fps=25,
            width=480,
            height=360,
            title=f"{label(methods[0])}: robot {int(np.argmin(fault.motor_off[0]))} fails at {at:.2f} s",
        )


# -- report ------------------------------------------------------------------------------------


def _cell(r: dict) -> str:
    if r["condition"] == "none":
        return f"{r['successes']}/{r['n']}"
    mean = "—" if r["mean_recovery_s"] is None else f"{r['mean_recovery_s']:.2f} s"
    return f"{r['successes']}/{r['n']} ({mean})"


def tables(card: list[dict], matrix: list[dict], label=lambda m: m) -> str:
    """The card per team size (cells: strict successes, mean recovery time) and the matrix."""
    parts = []
    for n in sorted({r["n_robots"] for r in card}):
        methods = list(dict.fromkeys(r["method"] for r in card if r["n_robots"] == n))
        cells = {(r["method"], r["condition"]): r for r in card if r["n_robots"] == n}
        parts += [
            f"**N = {n}**: strict successes (mean recovery time)",
            "",
            "| method | " + " | ".join(CONDITIONS) + " |",
            "|---|" + "---|" * len(CONDITIONS),
        ]
        parts += ["| " + label(m) + " | " + " | ".join(_cell(cells[m, c]) for c in CONDITIONS) + " |" for m in methods]
        parts.append("")
    if matrix:
        methods = list(dict.fromkeys([r["three"] for r in matrix] + [r["two"] for r in matrix]))
        cells = {(r["three"], r["two"]): r for r in matrix}
        parts += [
            f"**Mixed teams, N = {MIXED_N}**: strict successes of {SPLIT} robots on the row's method (robots "
            f"0-{SPLIT - 1}) and {MIXED_N - SPLIT} on the column's",
            "",
            "| 3 \\ 2 | " + " | ".join(methods) + " |",
            "|---|" + "---|" * len(methods),
        ]
        parts += [
            "| "
            + a
            + " | "
            + " | ".join("—" if a == b else f"{cells[a, b]['successes']}/{cells[a, b]['n']}" for b in methods)
            + " |"
            for a in methods
        ]
        parts.append("")
    return "\n".join(parts)


def study_section(config, results: dict, label=lambda m: m) -> list[str]:
    """The study's section: what each perturbation is, the card, the matrix, the figure and the video."""
    part = results["scorecard"]
    n = max(config.scorecard_teams)
    best, worst = best_and_worst(part["card"], SHOWN, n)
    film = (
        [
            f"Video: [{label(best)} through a mid-episode motor failure](fault_{best}{n}.mp4) (the twin's "
            "trajectory replayed in MuJoCo).",
            "",
        ]
        if config.video_teams
        else []
    )
    return [
        "## Faults while it runs (scorecard)",
        "",
        f"Every decentralised method against a perturbation that strikes mid-episode, on the {config.n_test} test "
        f"targets (twin), each drawn per episode from seed {FAULT_SEED}, the same for every method. Cells: strict "
        "successes and, in brackets, the mean recovery time: from the fault to the start of the final stretch "
        "within 2 cm, over the episodes that got back for good. The oracle plans once, at the start, and does "
        "not replan after a fault: its row is a plan that ignores the fault, not a bound. Alone: "
        "`cable-mj faults --out DIR`; one cell: `cable-mj evaluate --backend twin --fault NAME` "
        "(`--team M1,...,MN` for a mixed team).",
        "",
        *why_list(),
        "",
        tables(part["card"], part["matrix"], label),
        f"![the object's path through a motor failure, {label(best)} and {label(worst)}](fig_fault_path.png)",
        "",
        *film,
    ]


def why_list() -> list[str]:
    """The perturbations, what each draws and why its sizes are plausible."""
    return [f"- `{p.name}`: {p.summary}. {p.why}" for p in PERTURBATIONS.values()]
