# Tolerances of the tables CI reproduces (tests/test_pipeline_e2e.py), per table and
# column; `default` applies to numeric columns not listed.  The demo corpus is
# generated from a fixed seed and PCA is an exact eigendecomposition, so the numbers
# agree to floating-point rounding across BLAS builds; the tolerances allow that and
# no more.  Counts (n_*) must match exactly.
#
# `neural`: the rows of the trained models (kind ae, vae, cvae, gplvm in configs/demo.yaml).
# Training amplifies a CPU's rounding (another BLAS kernel moved bimanual/ae_pos test MSE by
# 11 %), so their four training-dependent columns are compared with a relative tolerance per
# "dataset/model": 3 x the largest relative deviation from the mean over training seeds 0..9,
# measured in tests/expected/neural_spread.csv by bench/neural_spread.py (atol 0; their counts
# stay exact).  README.md beside this file gives the rule, why, and the measured numbers;
# tests/test_expected_tables.py checks that these values follow from the CSV.
headline:
  default: {rtol: 1.0e-6, atol: 1.0e-10}
  n_synergies: {rtol: 0, atol: 0}
  n_synergies_85pct: {rtol: 0, atol: 0}
  n_synergies_90pct: {rtol: 0, atol: 0}
  n_train: {rtol: 0, atol: 0}
  n_test: {rtol: 0, atol: 0}
  neural: &neural
    bimanual/ae_pos: {explained_variance_pct: 0.00014, test_error_pct: 0.61, test_explained_variance_pct: 0.0037, test_mse: 1.2}
    bimanual/ae_posvel: {explained_variance_pct: 0.00029, test_error_pct: 0.31, test_explained_variance_pct: 0.0099, test_mse: 0.59}
    bimanual/vae_pos: {explained_variance_pct: 0.00094, test_error_pct: 0.33, test_explained_variance_pct: 0.0059, test_mse: 0.67}
    bimanual/vae_posvel: {explained_variance_pct: 0.00074, test_error_pct: 0.37, test_explained_variance_pct: 0.0068, test_mse: 0.77}
    grasps/cvae_pos: {explained_variance_pct: 0.0018, test_error_pct: 0.58, test_explained_variance_pct: 0.038, test_mse: 1.3}
    grasps/gplvm_pos: {explained_variance_pct: 0.0022, test_error_pct: 0.41, test_explained_variance_pct: 0.014, test_mse: 0.84}
    grasps/vae_pos: {explained_variance_pct: 0.0017, test_error_pct: 0.52, test_explained_variance_pct: 0.021, test_mse: 1.1}
error_curve:
  default: {rtol: 1.0e-6, atol: 1.0e-10}
  n_synergies: {rtol: 0, atol: 0}
  neural: *neural                   # the same trainings: their test_error_pct and test_mse
retarget:                         # CLIK is deterministic (seeded restarts)
  default: {rtol: 1.0e-6, atol: 1.0e-9}
  recordings: {rtol: 0, atol: 0}
  frames: {rtol: 0, atol: 0}
  invalid_frames: {rtol: 0, atol: 0}
