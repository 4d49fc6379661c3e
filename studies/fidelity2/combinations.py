"""Which contact-model combinations does Debian's LIGGGHTS-PUBLIC 3.8.0 binary run?

`liggghts -h` lists the normal, tangential, rolling and cohesion models one by one, but only some
of their combinations are compiled in.  For each combination that fidelity study II may use,
this renders a deck of 300 steps (spheres poured onto a mesh plate, the same model in
`pair_style gran` and `fix wall/gran`, every material property any of the models needs) and
runs it.  Prints a Markdown table and writes it to OUT (default docs/dem-fidelity2/combinations.md).

Usage: python studies/fidelity2/combinations.py [--out FILE]
"""
from __future__ import annotations

import argparse
import itertools
import subprocess
import sys
import tempfile
from pathlib import Path

from dem import io
from dem.liggghts.mesh import plate_triangles, write_stl
from dem.liggghts.runner import binary_version, resolve_binary

NORMAL = ["hertz", "hooke", "hertz/stiffness", "hooke/stiffness"]
TANGENTIAL = ["history", "no_history"]
ROLLING = [None, "epsd2", "cdt"]
CONTROLS = ["model no_such_model tangential history", "model hertz tangential tan_luding",
            "model luding tangential history", "model thornton_ning tangential history"]

DECK = """atom_style sphere
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region domain block -0.02 0.02 -0.02 0.02 -0.01 0.03 units box
create_box 2 domain
neighbor 0.0002 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 1e7 1e7
fix m2 all property/global poissonsRatio peratomtype 0.3 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 2 0.5 0.5 0.5 0.5
fix m4 all property/global coefficientFriction peratomtypepair 2 0.5 0.5 0.5 0.5
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 0.1 0.1 0.1 0.1
fix m6 all property/global characteristicVelocity scalar 0.5
fix m7 all property/global kn peratomtypepair 2 50 50 50 50
fix m8 all property/global kt peratomtypepair 2 30 30 30 30
fix m9 all property/global gamman peratomtypepair 2 0.001 0.001 0.001 0.001
fix m10 all property/global gammat peratomtypepair 2 0.001 0.001 0.001 0.001
pair_style gran {model}
pair_coeff * *
timestep 1e-6
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix plate all mesh/surface file plate.stl type 2
fix walls all wall/gran {model} mesh n_meshes 1 meshes plate
fix pts all particletemplate/sphere 15485863 atom_type 1 density constant 7850 radius constant 0.0004
fix pdd all particledistribution/discrete 32452843 1 pts 1.0
region ins block -0.005 0.005 -0.005 0.005 0.0005 0.004 units box
fix ins all insert/pack seed 49979687 distributiontemplate pdd insert_every once overlapcheck yes all_in yes &
    particles_in_region 40 region ins
fix integr all nve/sphere
run 300
"""


def model_string(normal: str, tangential: str, rolling: str | None) -> str:
    return f"model {normal} tangential {tangential}" + (f" rolling_friction {rolling}" if rolling else "")


def check(exe: str, model: str, scratch: Path) -> tuple[bool, str]:
    write_stl(scratch / "plate.stl", plate_triangles(0.015), "plate")
    (scratch / "in.check").write_text(DECK.format(model=model))
    proc = subprocess.run([exe, "-in", "in.check", "-log", "log.check", "-echo", "none"], cwd=scratch,
                          capture_output=True, text=True, errors="replace", timeout=300)
    err = next((ln.strip() for ln in (proc.stdout + proc.stderr).splitlines() if ln.startswith("ERROR")), "")
    ok = proc.returncode == 0 and not err and "Loop time" in proc.stdout
    return ok, err or ("" if ok else f"exit {proc.returncode}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/dem-fidelity2/combinations.md")
    args = ap.parse_args(argv)
    exe = resolve_binary(None)
    lines = [f"Contact-model combinations in {binary_version(exe)} (`{exe}`), each run for 300 steps "
             "(`python studies/fidelity2/combinations.py`):", "",
             "| model string | runs | LIGGGHTS's error |", "|---|---|---|"]
    models = [model_string(*c) for c in itertools.product(NORMAL, TANGENTIAL, ROLLING)]
    # controls: the check must be able to fail (an unknown model; a combination not compiled in)
    models += CONTROLS
    for model in models:
        with tempfile.TemporaryDirectory() as d:
            ok, err = check(exe, model, Path(d))
        lines.append(f"| `{model}` | {'yes' if ok else 'no'} | {err} |")
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    io.ensure_writable_dir(out.parent, option="--out")
    io.write_text(out, text)
    return 0


if __name__ == "__main__":
    from dem.cli_args import run_guarded

    sys.exit(run_guarded(main, Path(__file__).name))
