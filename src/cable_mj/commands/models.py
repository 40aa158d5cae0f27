"""``cable-mj build-models``: regenerate the committed MJCF files from the generator."""

from __future__ import annotations

from pathlib import Path

from cable_mj.io.outputs import OutputFile, claim, show
from cable_mj.io.package_data import models_dir
from cable_mj.physics.model import to_xml
from cable_mj.physics.params import CableParams

#: The models shipped in ``models/``: file name -> parameters.
SHIPPED_MODELS = {"cable3.xml": CableParams(n_robots=3), "cable5.xml": CableParams(n_robots=5)}
MODELS_DIR = models_dir()


def register(sub) -> None:
    p = sub.add_parser("build-models", help="write models/cable3.xml and models/cable5.xml")
    p.add_argument("--out", type=Path, default=MODELS_DIR, help="directory to write (default: models/)")
    p.set_defaults(func=run)


def run(args) -> int:
    files = {name: OutputFile(args.out / name, "model file") for name in SHIPPED_MODELS}
    with claim(*files.values()):
        for name, params in SHIPPED_MODELS.items():
            files[name].write_text(to_xml(params))
            print(f"wrote {show(files[name].path)}")
    return 0
