"""``cable-mj show NAME``: plot a trained GFS team's membership functions and rule tables
(PNG), or export each robot's FIS as a MATLAB Fuzzy Logic Toolbox ``.fis`` file."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import read_controller, shipped_path
from cable_mj.io.outputs import OutputFile, claim, show


def register(sub) -> None:
    p = sub.add_parser("show", help="plot a trained GFS (membership functions, rule table) or export .fis")
    p.add_argument("name", help="shipped controller name (gfs3, gfs5, gfs-shared) or a path to a controller file")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="PNG to write (default: runs/NAME_fis.png; never a tracked file unless named here)",
    )
    p.add_argument("--fis", type=Path, default=None, metavar="OUT_DIR", help="write one MATLAB .fis per robot here")
    p.set_defaults(func=run)


def resolve(name: str) -> Path:
    """A path as given, else the shipped ``controllers/NAME.json``."""
    path = Path(name)
    return path if path.suffix == ".json" or path.exists() else shipped_path(f"{name}.json")


def run(args) -> int:
    path = resolve(args.name)
    if args.fis is None:
        png = OutputFile(args.out or Path("runs") / f"{path.stem}_fis.png", "--out figure", suffix=".png")
    from cable_mj.methods.gfs import fuzzy  # compiles numba kernels on import: after the path checks

    kind = read_controller(path)["kind"]
    if kind not in fuzzy.KINDS:
        raise CableMJError(
            f"{show(path)} holds a {kind!r} controller; show draws fuzzy ones ({', '.join(fuzzy.KINDS)})"
        )
    genes, frame, _ = fuzzy.load_team(path, kind=kind)
    stem = path.stem
    if args.fis is not None:
        files = [
            (OutputFile(args.fis / f"{stem}_robot{i}.fis", "--fis file"), g, f"{stem}_robot{i}")
            for i, g in enumerate(genes)
        ]
        with claim(*(out for out, _, _ in files)):
            for out, g, name in files:
                out.write_text(to_matlab_fis(g, name, frame))
                print(f"wrote {show(out.path)}")
    else:
        with claim(png):
            png.write_bytes(plot_team(genes, frame, stem))
        print(f"wrote {show(png.path)}")
    return 0


# -- MATLAB .fis export ------------------------------------------------------------------------


def _num(v: float) -> str:
    return f"{v:.17g}"


def _mf_lines(names, triangles) -> list[str]:
    return [
        f"MF{k + 1}='{n}':'trimf',[{' '.join(_num(v) for v in tri)}]"
        for k, (n, tri) in enumerate(zip(names, triangles))
    ]


def to_matlab_fis(genes: np.ndarray, name: str, frame: str = "world") -> str:
    """One FIS in MATLAB's text format (Version 2.0, mamdani, min/max/min/max/centroid)."""
    from cable_mj.methods.gfs import fuzzy

    lines = [
        "[System]",
        f"Name='{name}'",
        "Type='mamdani'",
        "Version=2.0",
        f"NumInputs={fuzzy.N_INPUTS}",
        "NumOutputs=1",
        f"NumRules={fuzzy.N_RULES}",
        "AndMethod='min'",
        "OrMethod='max'",
        "ImpMethod='min'",
        "AggMethod='max'",
        "DefuzzMethod='centroid'",
        "",
    ]
    for i, (n, sets) in enumerate(zip(fuzzy.INPUT_NAMES[frame], fuzzy.input_sets(genes))):
        lines += [
            f"[Input{i + 1}]",
            f"Name='{n}'",
            "Range=[-1 1]",
            f"NumMFs={fuzzy.N_INPUT_SETS}",
            *_mf_lines([f"mf{k + 1}" for k in range(fuzzy.N_INPUT_SETS)], sets),
            "",
        ]
    r = fuzzy.OUTPUT_RANGE
    lines += [
        "[Output1]",
        "Name='volts'",
        f"Range=[{_num(-r)} {_num(r)}]",
        f"NumMFs={fuzzy.N_OUTPUT_SETS}",
        *_mf_lines([f"out{j + 1}" for j in range(fuzzy.N_OUTPUT_SETS)], fuzzy.output_sets(genes)),
        "",
        "[Rules]",
    ]
    lines += [
        f"{' '.join(str(k + 1) for k in a)}, {c + 1} (1) : 1"
        for a, c in zip(fuzzy.RULE_ANTECEDENTS, fuzzy.consequents(genes))
    ]
    return "\n".join(lines) + "\n"


# -- plot ----------------------------------------------------------------------------------------


def plot_team(genes: np.ndarray, frame: str, title: str) -> bytes:
    """One row per robot: the four inputs' sets, the output sets, the 9 x 9 rule table (PNG bytes)."""
    import matplotlib

    from cable_mj.methods.gfs import fuzzy

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = fuzzy.INPUT_NAMES[frame]
    n = len(genes)
    fig, axes = plt.subplots(n, 6, figsize=(20, 2.6 * n + 0.6), squeeze=False)
    x_in, x_out = np.linspace(-1, 1, 801), fuzzy.UNIVERSE
    for i, g in enumerate(genes):
        for k, sets in enumerate(fuzzy.input_sets(g)):
            _plot_sets(axes[i, k], x_in, sets, [f"mf{s + 1}" for s in range(3)], f"robot {i}: {names[k]}")
        _plot_sets(axes[i, 4], x_out, fuzzy.output_sets(g), [f"out{j + 1}" for j in range(5)], f"robot {i}: volts")
        _plot_rules(axes[i, 5], fuzzy.consequents(g), names)
    fig.suptitle(f"{title}: learned membership functions and rules")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return buf.getvalue()


def _plot_sets(ax, x, triangles, labels, title) -> None:
    from cable_mj.methods.gfs import fuzzy

    for tri, label in zip(triangles, labels):
        ax.plot(x, fuzzy.sample_triangles(np.asarray(tri), x), label=label)
    ax.set_title(title, fontsize=9)
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=6, loc="upper center", ncol=len(labels))


def _plot_rules(ax, consequent, names) -> None:
    """Rows: (input 1, input 2) set pairs; columns: (input 3, input 4) pairs; cell: out k."""
    table = consequent.reshape(9, 9) + 1
    im = ax.imshow(table, cmap="coolwarm", vmin=1, vmax=5)
    pairs = [f"{a + 1}{b + 1}" for a in range(3) for b in range(3)]
    ax.set_yticks(range(9), pairs, fontsize=6)
    ax.set_xticks(range(9), pairs, fontsize=6)
    ax.set_ylabel(f"{names[0]},{names[1]} mf", fontsize=7)
    ax.set_xlabel(f"{names[2]},{names[3]} mf", fontsize=7)
    for (r, c), v in np.ndenumerate(table):
        ax.text(c, r, str(v), ha="center", va="center", fontsize=6)
    ax.set_title("rules -> out k", fontsize=9)
    ax.figure.colorbar(im, ax=ax, fraction=0.046)
