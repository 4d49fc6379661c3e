"""The tiny campaign that the campaign tests share (2 l/w x 2 Gamma, one replica, a few
periods of each stage: seconds per run in LIGGGHTS)."""

TINY = """
name = "{name}"
shapes = [0.3, 0.6]
gammas = [2.0, 3.0]
replicas = 1
seed = 5
t_collapse = 0.1333
[overrides]
t_prep = 0.0667
t_settle = 0.02
t_rest = 0.0333
ramp_periods = 2
column_height = 0.005
tube_diameter = 0.018
plate_half_width = 0.04
{extra}
"""


def write_spec(tmp_path, name="tiny", extra=""):
    path = tmp_path / f"{name}.toml"
    path.write_text(TINY.format(name=name, extra=extra))
    return path
