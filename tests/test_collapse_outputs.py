"""Reading LIGGGHTS's output back, on small synthetic files and a committed dump (no LIGGGHTS)."""
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dem.cli import main
from dem.liggghts.collapse import read_collapse
from dem.liggghts.specs import column_spec
from dem.liggghts.runner import LiggghtsOutputError
from postprocess.vtk import read_frame

from stage_records import finished_preparation

TAU, BETA, FLOOR, H0 = 0.5, 0.8, 0.3, 0.004  # s, -, h/h0, m
F, SPP, T0, PERIODS, N0 = 30.0, 100, 1200, 60, 10


def curve(t):
    return FLOOR + (1 - FLOOR) * np.exp(-((t / TAU) ** BETA))


def synthetic_run(root: Path, periods=PERIODS, bodies_end=N0, stop=True, mean_rows=None) -> Path:
    """A finished preparation's record and a collapse directory as LIGGGHTS leaves it."""
    prep = root / "prep-lw0.400-s1-x"
    run = prep / "collapse-g2.000-y"
    (run / "frames").mkdir(parents=True)
    finished_preparation(prep, column_spec(0.4), bodies=N0, steps=T0, column_height=H0, N_mean_dem=3.5, phi_f=0.15)
    dt = 1 / (F * SPP)
    (run / "timing.json").write_text(json.dumps({"lw": 0.4, "gamma": 2.0, "f": F, "dt": dt, "steps_per_period": SPP,
                                                 "t0_step": T0, "ramp": 10 / F, "collapse_steps": PERIODS * SPP}))
    steps = T0 + SPP * np.arange(periods + 1)
    h = H0 * curve((steps - T0) * dt)
    n = np.full(periods + 1, N0)
    n[-1] = bodies_end
    # LIGGGHTS's ave/time files: comment lines, then step and values; rows before t0 (the preparation) too
    (run / "h_phase.txt").write_text("# Time-averaged data for fix hphase\n# TimeStep c_hz v_nbody\n"
                                     f"{T0 - SPP} {H0:.9g} {N0}\n"
                                     + "".join(f"{s} {v:.12g} {k}\n" for s, v, k in zip(steps, h, n)))
    rows = list(zip(steps[1:], h[1:]))[: mean_rows]
    (run / "h_mean.txt").write_text("# Time-averaged data for fix hmean\n# TimeStep c_hz\n"
                                    + "".join(f"{s} {v:.12g}\n" for s, v in rows))
    log = "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\nStep Atoms KinEng\n" + "".join(
        f"{T0 + k * 5 * SPP} 270 1e-6\n" for k in range(periods // 5))
    if stop:
        log += f"DEM_STOP {steps[-1]}\n"
    (run / "log.liggghts").write_text(log)
    return run


def test_read_collapse_recovers_a_known_curve(tmp_path):
    run = synthetic_run(tmp_path)
    res = read_collapse(run)
    assert res.model == "floor"
    assert res.tau == pytest.approx(TAU, rel=1e-3) and res.beta == pytest.approx(BETA, rel=1e-3)
    assert res.floor == pytest.approx(FLOOR, abs=1e-3)
    # t50 of h/h0 = c + (1 - c) exp(-(t/tau)^beta), by hand: tau (-ln((0.5 - c)/(1 - c)))^(1/beta) = 0.6628 s
    assert res.t50 == pytest.approx(0.5 * (-math.log(0.2 / 0.7)) ** 1.25, rel=1e-3)
    assert res.t50 == pytest.approx(0.6628, abs=1e-3)
    assert res.h0 == pytest.approx(H0) and res.sim_seconds == pytest.approx(PERIODS / F)
    assert res.bodies == N0 and res.lost_bodies == 0 and res.stopped_early is False
    h = pd.read_csv(run / "h.csv")
    assert len(h) == PERIODS and h.t.iloc[0] == pytest.approx(1 / F) and h.t.iloc[-1] == pytest.approx(PERIODS / F)
    assert np.allclose(h.h_over_h0, curve(h.t), atol=1e-9)
    assert "<Collection>" in (run / "frames.pvd").read_text()  # an empty collection: no frames dumped


def test_lost_bodies_count_as_fallen_and_a_blow_up_is_an_error(tmp_path):
    run = synthetic_run(tmp_path / "a", bodies_end=8)
    res = read_collapse(run)
    assert res.lost_bodies == 2
    assert pd.read_csv(run / "h.csv").bodies.iloc[-1] == 8
    with pytest.raises(LiggghtsOutputError, match="blow-up or runaway pile: 6 of 10 bodies lost"):
        read_collapse(synthetic_run(tmp_path / "b", bodies_end=4))


@pytest.mark.parametrize("kw, match", [({"stop": False}, "did not finish"),
                                       ({"mean_rows": PERIODS - 5}, "truncated")])
def test_unfinished_or_truncated_output_is_an_error(tmp_path, kw, match):
    with pytest.raises(LiggghtsOutputError, match=match):
        read_collapse(synthetic_run(tmp_path, **kw))


def test_column_fit_refits_a_run_directory(tmp_path, capsys):
    run = synthetic_run(tmp_path)
    (run / "result.json").write_text(json.dumps({"tau": 99.0, "wall_seconds": 12.5, "software": {"dem": "old"}}))
    assert main(["column", "fit", str(run)]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["tau"] == pytest.approx(TAU, rel=1e-3) and printed["run_dir"] == str(run)
    rec = json.loads((run / "result.json").read_text())
    assert rec["tau"] == pytest.approx(TAU, rel=1e-3)
    assert rec["wall_seconds"] == 12.5 and rec["software"] == {"dem": "old"}  # kept from the run
    assert main(["column", "fit", str(tmp_path)]) == 2
    assert "not a collapse run directory" in capsys.readouterr().err


def test_committed_liggghts_dump_parses():
    from dem.liggghts.clump import sphere_chain
    from dem.liggghts.poses import fit_poses

    data = Path(__file__).parent / "data" / "liggghts_dump"
    frame = read_frame(data / "column.vtu")
    spheres = np.loadtxt(data / "clump.txt")
    assert frame.n_bodies * len(spheres) == len(frame.points)
    ids, pos, quat, rms = fit_poses(frame.points, frame.atom_id, frame.body, spheres[:, :3])
    assert rms.max() < 1e-8
    spec = column_spec(0.4)
    assert np.allclose(spheres[:, :3], sphere_chain(spec.shape, spec.D)[:, :3], atol=1e-12)
