#!/bin/bash
# Tables and figures of the fidelity study, factor by factor, into docs/dem-fidelity/<factor>/
# (from the shared store runs/fidelity; campaigns not run yet are listed as such).
set -eu
cd "$(dirname "$0")/../.."
s=studies/fidelity
out=docs/dem-fidelity
group() { local name=$1; shift; dem campaign compare "${@/#/$s/}" --out "$out/$name" | sed "s/^/$name: /"; }
group numerics   dt_0.1.toml dt_0.2.toml
group damping    dt_0.2.toml restitution_0.2.toml
group friction   dt_0.2.toml friction_0.2.toml friction_0.8.toml rolling_0.1.toml
group stiffness  dt_0.2.toml youngs_1e8.toml
group preparation dt_0.2.toml prep_5s.toml
group surface    dt_0.2.toml spacing_0.5.toml section_flat.toml
group geometry   dt_0.2.toml lift.toml height_2.6w.toml
group vibration  gamma_scan.toml long_low_gamma.toml
group standing   standing_baseline.toml standing_restitution_0.2.toml standing_friction_0.8.toml \
                 standing_youngs_1e8.toml standing_prep_5s.toml
group all        dt_0.2.toml dt_0.1.toml restitution_0.2.toml friction_0.2.toml friction_0.8.toml rolling_0.1.toml \
                 youngs_1e8.toml prep_5s.toml spacing_0.5.toml section_flat.toml lift.toml height_2.6w.toml gamma_scan.toml
if ls $s/shapes*.toml >/dev/null 2>&1; then group shapes $(cd $s && ls shapes*.toml); fi
