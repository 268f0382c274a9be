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
#
# `clik`: the rows of the datasets retargeted by CLIK (kinect_* onto the robot hands, mvnx_kuka).
# On targets out of a hand's reach the CLIK stops in flat valleys where a CPU's OpenBLAS kernels
# move the stopping point (AVX-512 against AVX2 kernels moved the Allegro PCA's explained
# variance by 3e-4 relative), so the columns that moved are compared within 3 x the largest
# relative deviation over four CPU-kernel variants, measured in tests/expected/clik_spread.csv by
# bench/clik_spread.py (atol: the table's default; counts stay exact; README.md beside this file).
headline:
  default: {rtol: 1.0e-6, atol: 1.0e-10}
  n_synergies: {rtol: 0, atol: 0}
  n_synergies_85pct: {rtol: 0, atol: 0}
  n_synergies_90pct: {rtol: 0, atol: 0}
  n_train: {rtol: 0, atol: 0}
  n_test: {rtol: 0, atol: 0}
  neural: &neural
    bimanual/ae_pos: {explained_variance_pct: 0.00021, test_error_pct: 0.58, test_explained_variance_pct: 0.0037, test_mse: 1.1}
    bimanual/ae_posvel: {explained_variance_pct: 0.00039, test_error_pct: 0.31, test_explained_variance_pct: 0.0097, test_mse: 0.63}
    bimanual/vae_pos: {explained_variance_pct: 0.00094, test_error_pct: 0.32, test_explained_variance_pct: 0.0059, test_mse: 0.66}
    bimanual/vae_posvel: {explained_variance_pct: 0.00074, test_error_pct: 0.37, test_explained_variance_pct: 0.0068, test_mse: 0.77}
    grasps/cvae_pos: {explained_variance_pct: 0.0012, test_error_pct: 0.59, test_explained_variance_pct: 0.04, test_mse: 1.3}
    grasps/gplvm_pos: {explained_variance_pct: 0.0022, test_error_pct: 0.41, test_explained_variance_pct: 0.014, test_mse: 0.84}
    grasps/vae_pos: {explained_variance_pct: 0.0014, test_error_pct: 0.57, test_explained_variance_pct: 0.024, test_mse: 1.3}
  clik:                           # CLIK-retargeted rows: 3 x their CPU-kernel spread (clik_spread.csv)
    kinect_allegro/pca_pos: {explained_variance_pct: 0.0015, test_error_pct: 0.00066, test_explained_variance_pct: 0.0005, test_mse: 0.0014}
    kinect_shadow/pca_pos: {explained_variance_pct: 1.2e-05, test_error_pct: 0.00012, test_explained_variance_pct: 6.5e-05, test_mse: 0.00023}
error_curve:
  default: {rtol: 1.0e-6, atol: 1.0e-10}
  n_synergies: {rtol: 0, atol: 0}
  neural: *neural                   # the same trainings: their test_error_pct and test_mse
  clik:                           # CLIK-retargeted rows: 3 x their CPU-kernel spread (clik_spread.csv)
    kinect_allegro/pca_pos: {test_error_pct: 0.017, test_mse: 0.033}
    kinect_shadow/pca_pos: {test_error_pct: 0.00082, test_mse: 0.0017}
    kinect_ub/pca_pos: {test_mse: 3.2e-06}
retarget:                         # joint maps to rounding; CLIK rows below
  default: {rtol: 1.0e-6, atol: 1.0e-9}
  recordings: {rtol: 0, atol: 0}
  frames: {rtol: 0, atol: 0}
  invalid_frames: {rtol: 0, atol: 0}
  clik:                           # CLIK-retargeted rows: 3 x their CPU-kernel spread (clik_spread.csv)
    kinect_allegro/kinect: {limit_frames_pct: 0.00079, limit_motor_frames_pct: 0.014, residual_mean_mm: 8.8e-05, residual_p50_mm: 0.25}
    kinect_shadow/kinect: {limit_frames_pct: 0.0066, limit_motor_frames_pct: 0.0094, residual_mean_mm: 8.5e-06, residual_p50_mm: 0.0013}
