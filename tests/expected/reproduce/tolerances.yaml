# How closely `make reproduce-check` must reproduce small.csv (tests/expected_reproduce.py).
# `configs`: the seed configs CI runs on the small corpus (small.yaml's overrides).  Measured on
# this 2-core machine, shared: seed002 50 s, seed003 39 s (docs/reproduction.md has all five).
configs: [seed002, seed003]
# Deterministic rows (PCA, VMP, manipulation synergies, CLIK): eigendecompositions and least squares
# of a corpus generated from a fixed seed, to rounding, as tests/expected/tolerances.yaml.
default: {rtol: 1.0e-6, atol: 1.0e-10}
# Rows of trained models (ae, vae, cvae, gplvm; PI²): NOT measured for these settings (the small
# runs train 20-40 epochs, not the demo's); 1.3 is the loosest tolerance tests/expected/README.md
# measured for the demo's neural rows (grasps/cvae_pos test_mse).  Re-measure before tightening.
neural_rtol: 1.3
