# The seeds' numbers and claims that synpipe's runs can be set beside (`synpipe reproduce`), typed
# in from ../shared/seeds/*.txt.  The seed texts carry no page numbers: `source` names the section,
# paragraph, table or figure.  Each entry: `ours` selects our number(s) from the run of `config`
# (reports/<config>/{metrics,sweep,grasp,grasp_learning}.parquet; metric names:
# synpipe/core/metric_names.py), `rule` says how to judge (synpipe/reproduce/judge.py), `if_not` is
# the reason we believe is behind a miss.  The tolerances are ours, not the papers': 20 % for a
# number, 0.05 for a fraction of variance; the papers state no uncertainty.
#
# Never edit a `paper` value to match a result: it is what the seed prints.
values:
  # ------------------------------------------------------------------ seed 000 (bimanual VAE)
  - id: s000_mse_pos
    seed: "000"
    what: "test MSE, posture only: the VAE (5 latent dims) against PCA (5 components)"
    source: "seed 000, Sect. V-A (Autoencoder Validation), par. 1: 0.0022 and 0.0067"
    config: seed000
    unit: rad²
    paper: {vae: 0.0022, pca: 0.0067}
    ours:
      vae: {dataset: bimanual, model: vae_pos, split: test, metric: mse}
      pca: {dataset: bimanual, model: pca_pos, split: test, metric: mse}
    rule: {relative: 0.2, direction: "vae < pca"}
    if_not: "the demo corpus is synthetic (a 3-D latent decoded by a fixed network), not the KIT recordings"
  - id: s000_mse_posvel
    seed: "000"
    what: "test MSE, posture and velocity: the VAE (10 latent dims) against PCA (10 components)"
    source: "seed 000, Sect. V-A (Autoencoder Validation), par. 1: 0.0024 and 0.0039"
    config: seed000
    unit: rad²
    paper: {vae: 0.0024, pca: 0.0039}
    ours:
      vae: {dataset: bimanual, model: vae_posvel, split: test, metric: mse}
      pca: {dataset: bimanual, model: pca_posvel, split: test, metric: mse}
    rule: {relative: 0.2, direction: "vae < pca"}
    if_not: "the demo corpus is synthetic, not the KIT recordings"
  - id: s000_improvement_38
    seed: "000"
    what: "the VAE improves reconstruction by at least 38 % over PCA (posture only; vae < 0.62 pca)"
    source: "seed 000, Abstract and Sect. V-A par. 1 ('improves reconstruction by at least 38 %')"
    config: seed000
    unit: rad²
    paper: "at least 38 % lower MSE than PCA"
    ours:
      vae: {dataset: bimanual, model: vae_pos, split: test, metric: mse}
      pca: {dataset: bimanual, model: pca_pos, split: test, metric: mse}
    rule: {direction: "vae < 0.62*pca"}
    if_not: "the demo corpus's nonlinearity is milder than the KIT recordings', or the VAE is under-trained"
  - id: s000_posture_variation
    seed: "000"
    what: "mean posture variation at latent step 0.1: the VAE against PCA (posture, 5 dims)"
    source: "seed 000, Sect. V-A, par. 2-3: 4.1e-4 (autoencoder) and 7.1e-4 (PCA)"
    config: seed000
    unit: rad
    paper: {vae: 0.00041, pca: 0.00071}
    ours:
      vae: {dataset: bimanual, model: vae_pos, split: train, metric: posture_variation}
      pca: {dataset: bimanual, model: pca_pos, split: train, metric: posture_variation}
    rule: {relative: 0.2, direction: "vae < pca"}
    if_not: "the seed does not say how its latent units are scaled; ours are the models' own"
  - id: s000_fig2_best_dim_pos
    seed: "000"
    what: "Fig. 2: the latent dimension with the lowest validation error, AE posture"
    source: "seed 000, Sect. IV-A par. 1 and Fig. 2 ('the reproduction error within the validation data set is optimal for these dimensions': 5)"
    config: seed000
    unit: dims
    paper: 5
    ours: {table: sweep, dataset: bimanual, model: ae_pos, split: val, metric: error_pct, agg: argmin, by: dim}
    rule: {absolute: 0}
    if_not: "the demo corpus has a 3-D ground truth, so more dimensions than 3 add little; the seed's overfitting above 5 needs its data"
  - id: s000_fig2_best_dim_posvel
    seed: "000"
    what: "Fig. 2: the latent dimension with the lowest validation error, AE posture + velocity"
    source: "seed 000, Sect. IV-A par. 1 and Fig. 2 (optimal at 10)"
    config: seed000
    unit: dims
    paper: 10
    ours: {table: sweep, dataset: bimanual, model: ae_posvel, split: val, metric: error_pct, agg: argmin, by: dim}
    rule: {absolute: 0}
    if_not: "the demo corpus has a 3-D ground truth; the seed's optimum needs its data"
  - id: s000_fig2_ae_below_pca
    seed: "000"
    what: "Fig. 2: at 5 dimensions the AE's validation error lies below PCA's (posture)"
    source: "seed 000, Fig. 2 (AE pos below PCA pos) with Sect. V-A par. 1"
    config: seed000
    unit: "%"
    paper: "AE pos < PCA pos"
    ours:
      ae: {table: sweep, dataset: bimanual, model: ae_pos, split: val, metric: error_pct, dim: 5}
      pca: {table: sweep, dataset: bimanual, model: pca_pos, split: val, metric: error_pct, dim: 5}
    rule: {direction: "ae < pca"}
    if_not: "the AE is under-trained at these epochs, or the demo corpus is close to linear in 5 dims"
  # Table II, pour example (the Open rows of the table are garbled in the seed text: see s000_table2_open)
  - {id: s000_t2_pos_recon_gt, seed: "000", config: seed000, unit: rad², paper: 0.008,
     what: "Table II, pour, posture only: reconstruction against the ground truth",
     source: "seed 000, Table II (Pour Example, Only Posture, Reconstr. / Ground truth)",
     ours: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: reconstruction, condition: ground_truth, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, not Pour1_cs_ms_0_20l_02"}
  - {id: s000_t2_pos_eucl_gt, seed: "000", config: seed000, unit: rad², paper: 0.012,
     what: "Table II, pour, posture only: Euclidean (straight latent lines) against the ground truth",
     source: "seed 000, Table II (Pour Example, Only Posture, Euclidean / Ground truth)",
     ours: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: euclidean, condition: ground_truth, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_pos_eucl_rec, seed: "000", config: seed000, unit: rad², paper: 0.004,
     what: "Table II, pour, posture only: Euclidean against the reconstruction",
     source: "seed 000, Table II (Pour Example, Only Posture, Euclidean / Reconstr.)",
     ours: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: euclidean, condition: reconstruction, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_pos_riem_gt, seed: "000", config: seed000, unit: rad², paper: 0.013,
     what: "Table II, pour, posture only: Riemannian (geodesics) against the ground truth",
     source: "seed 000, Table II (Pour Example, Only Posture, Riemannian / Ground truth)",
     ours: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: riemannian, condition: ground_truth, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_pos_riem_rec, seed: "000", config: seed000, unit: rad², paper: 0.005,
     what: "Table II, pour, posture only: Riemannian against the reconstruction",
     source: "seed 000, Table II (Pour Example, Only Posture, Riemannian / Reconstr.)",
     ours: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: riemannian, condition: reconstruction, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_posvel_recon_gt, seed: "000", config: seed000, unit: rad², paper: 0.008,
     what: "Table II, pour, posture and velocity: reconstruction against the ground truth",
     source: "seed 000, Table II (Pour Example, Posture and Velocity, Reconstr. / Ground truth)",
     ours: {dataset: bimanual, model: vae_posvel, split: test, metric: motion_mse, method: reconstruction, condition: ground_truth, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, not Pour1_cs_ms_0_20l_02"}
  - {id: s000_t2_posvel_eucl_gt, seed: "000", config: seed000, unit: rad², paper: 0.011,
     what: "Table II, pour, posture and velocity: Euclidean against the ground truth",
     source: "seed 000, Table II (Pour Example, Posture and Velocity, Euclidean / Ground truth)",
     ours: {dataset: bimanual, model: vae_posvel, split: test, metric: motion_mse, method: euclidean, condition: ground_truth, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_posvel_eucl_rec, seed: "000", config: seed000, unit: rad², paper: 0.005,
     what: "Table II, pour, posture and velocity: Euclidean against the reconstruction",
     source: "seed 000, Table II (Pour Example, Posture and Velocity, Euclidean / Reconstr.)",
     ours: {dataset: bimanual, model: vae_posvel, split: test, metric: motion_mse, method: euclidean, condition: reconstruction, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_posvel_riem_gt, seed: "000", config: seed000, unit: rad², paper: 0.011,
     what: "Table II, pour, posture and velocity: Riemannian against the ground truth",
     source: "seed 000, Table II (Pour Example, Posture and Velocity, Riemannian / Ground truth)",
     ours: {dataset: bimanual, model: vae_posvel, split: test, metric: motion_mse, method: riemannian, condition: ground_truth, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - {id: s000_t2_posvel_riem_rec, seed: "000", config: seed000, unit: rad², paper: 0.005,
     what: "Table II, pour, posture and velocity: Riemannian against the reconstruction",
     source: "seed 000, Table II (Pour Example, Posture and Velocity, Riemannian / Reconstr.)",
     ours: {dataset: bimanual, model: vae_posvel, split: test, metric: motion_mse, method: riemannian, condition: reconstruction, task: pour},
     rule: {relative: 0.2}, if_not: "a synthetic pouring demonstration, with synpipe's key configurations"}
  - id: s000_t2_eucl_riem_similar
    seed: "000"
    what: "Table II, pour: Euclidean and Riemannian motions are similar (within 20 % of each other, posture only, ground truth)"
    source: "seed 000, Sect. V-C last par. ('The approaches based on Euclidean and Riemannian metrics ... yield generally similar results'); Table II: 0.012 and 0.013"
    config: seed000
    unit: rad²
    paper: {eucl: 0.012, riem: 0.013}
    ours:
      eucl: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: euclidean, condition: ground_truth, task: pour}
      riem: {dataset: bimanual, model: vae_pos, split: test, metric: motion_mse, method: riemannian, condition: ground_truth, task: pour}
    rule: {relative: 0.2, direction: ["riem < 1.2*eucl", "eucl < 1.2*riem"]}
    if_not: "on the demo corpus the latent metric is less even than on the seed's large training set"
  - id: s000_table2_open
    seed: "000"
    what: "Table II, open example (all eight numbers)"
    source: "seed 000, Table II (Open Example)"
    config: seed000
    unit: rad²
    paper: "unreadable in the seed text"
    not_produced: "the Open Example rows of Table II are garbled in ../shared/seeds/000_*.txt (headers only), so there is no paper number to compare; our open_bottle rows are in reports/seed000/metrics.parquet"
  - id: s000_figs_3_6
    seed: "000"
    what: "Figs. 3-6: trajectories and the geometric measure of the latent space"
    source: "seed 000, Figs. 3, 4, 5, 6"
    config: seed000
    unit: ""
    paper: "pictures"
    not_produced: "pictures with no numbers; the report draws the same kinds of figure (reports/seed000/index.html)"
  # ------------------------------------------------------------------ seed 001 (conditional postural synergies)
  - id: s001_vae_smoother_gplvm
    seed: "001"
    what: "latent smoothness S: the VAE's is lower (smoother) than the GP-LVM's"
    source: "seed 001, 'Conditional Postural Synergies', par. on Fig. 3 ('the VAE model has learned a smooth latent space ... the GP-LVM model exhibit irregular changes')"
    config: seed001
    unit: rad
    paper: "S(VAE) < S(GP-LVM)"
    ours:
      vae: {dataset: grasps, model: vae_pos2, split: train, metric: latent_smoothness_S, method: full}
      gplvm: {dataset: grasps, model: gplvm_pos2, split: train, metric: latent_smoothness_S, method: full}
    rule: {direction: "vae < gplvm"}
    if_not: "the GP-LVM on the demo grasps (a smooth 3-D ground truth) is not irregular"
  - id: s001_vae_smoother_ae
    seed: "001"
    what: "latent smoothness S: the VAE's is lower than the AE's"
    source: "seed 001, 'Conditional Postural Synergies', par. 1 ('VAEs have demonstrated the ability to learn smoother ... latent spaces compared to AEs (Chen et al. 2021)')"
    config: seed001
    unit: rad
    paper: "S(VAE) < S(AE)"
    ours:
      vae: {dataset: grasps, model: vae_pos2, split: train, metric: latent_smoothness_S, method: full}
      ae: {dataset: grasps, model: ae_pos2, split: train, metric: latent_smoothness_S, method: full}
    rule: {direction: "vae < ae"}
    if_not: "S is measured over each model's own latent box; a VAE's KL term spreads the codes differently from an AE's"
  - id: s001_regrasp_vae_gplvm
    seed: "001"
    what: "regrasps by straight latent lines: the smoother VAE's are more uniform (largest over mean step) than the GP-LVM's"
    source: "seed 001, 'Case Study: In-hand Regrasping', last par. ('models with smoother latent spaces manage to perform more successful regrasps')"
    config: seed001
    unit: "1"
    paper: "VAE regrasps better than GP-LVM's"
    ours:
      vae: {dataset: grasps, model: vae_pos2, split: test, metric: regrasp_step_ratio}
      gplvm: {dataset: grasps, model: gplvm_pos2, split: test, metric: regrasp_step_ratio}
    rule: {direction: "vae < gplvm"}
    if_not: "synpipe scores a regrasp by its step uniformity, not by the object's stability in a hand as the seed does"
  - id: s001_figs_cvae
    seed: "001"
    what: "Figs. 5-6: CVAE postures by grasp type and by grasp size"
    source: "seed 001, 'Conditional Postural Synergies', Figs. 5 and 6"
    config: seed001
    unit: ""
    paper: "pictures"
    not_produced: "pictures of Shadow-hand postures with no numbers; the CVAE's generated postures are in reports/seed001/generate.parquet"
  - id: s001_icub
    seed: "001"
    what: "Fig. 8: regrasps executed on the iCub"
    source: "seed 001, 'Case Study: In-hand Regrasping', Fig. 8"
    config: seed001
    unit: ""
    paper: "robot experiment"
    not_produced: "a physical robot experiment"
  # ------------------------------------------------------------------ seed 002 (synergy primitives)
  - id: s002_variance_6
    seed: "002"
    what: "variance explained by six PCA synergies of the 22 glove angles"
    source: "seed 002, Sect. III-B par. 2 ('six dimensions in synergy space, which represent 85.8% of the overall variance')"
    config: seed002
    unit: "1"
    paper: 0.858
    ours: {dataset: grasps, model: pca_pos, split: train, metric: cumulative_explained_variance, n_synergies: 6}
    rule: {absolute: 0.05}
    if_not: "the demo grasps are generated from a 3-D latent, so six synergies explain nearly all of their variance"
  - id: s002_vmp_start_goal
    seed: "002"
    what: "primitive error, start and goal adapted (% of the max joint angle)"
    source: "seed 002, Sect. IV-A par. 1 ('the primitive causes a representation error of 7.0 %')"
    config: seed002
    unit: "%"
    paper: 7.0
    ours: {dataset: grasps, model: vmp, split: train, metric: primitive_error_pct, method: vmp, condition: start_goal}
    rule: {relative: 0.2}
    if_not: "the demo's grasp trajectories vary less within a grasp type than the human demonstrations"
  - id: s002_vmp_via3
    seed: "002"
    what: "primitive error with three via-points at 1/4, 1/2, 3/4"
    source: "seed 002, Sect. IV-A par. 1 ('a reproduction error of 3.9 % can be achieved')"
    config: seed002
    unit: "%"
    paper: 3.9
    ours: {dataset: grasps, model: vmp, split: train, metric: primitive_error_pct, method: vmp, condition: via3}
    rule: {relative: 0.2}
    if_not: "the demo's grasp trajectories vary less within a grasp type than the human demonstrations"
  - id: s002_pca_error
    seed: "002"
    what: "error of the six-synergy PCA representation alone"
    source: "seed 002, Sect. IV-A par. 1 ('The PCA-based synergy representation has a reproduction error of 3.9 %')"
    config: seed002
    unit: "%"
    paper: 3.9
    ours: {dataset: grasps, model: vmp, split: train, metric: pca_error_pct}
    rule: {relative: 0.2}
    if_not: "the demo grasps are generated from a 3-D latent: six synergies leave less error"
  - id: s002_combined_error
    seed: "002"
    what: "combined error of PCA and VMP in sequence (three via-points)"
    source: "seed 002, Sect. IV-A par. 1 ('amounts to 5.9 % under the same conditions'); conclusion: 'less than 6%'"
    config: seed002
    unit: "%"
    paper: 5.9
    ours: {dataset: grasps, model: vmp, split: train, metric: combined_error_pct, method: vmp, condition: via3}
    rule: {relative: 0.2}
    if_not: "the demo's grasps are smoother and less varied than the human demonstrations"
  - id: s002_via_below_start_goal
    seed: "002"
    what: "via-points reduce the primitive error (via3 < start/goal)"
    source: "seed 002, Sect. IV-A par. 1: 7.0 % start/goal, 3.9 % with three via-points"
    config: seed002
    unit: "%"
    paper: {via3: 3.9, start_goal: 7.0}
    ours:
      via3: {dataset: grasps, model: vmp, split: train, metric: primitive_error_pct, method: vmp, condition: via3}
      start_goal: {dataset: grasps, model: vmp, split: train, metric: primitive_error_pct, method: vmp, condition: start_goal}
    rule: {relative: 0.2, direction: "via3 < start_goal"}
    if_not: "the demo's grasp trajectories vary less within a grasp type than the human demonstrations"
  - id: s002_combined_below_sum
    seed: "002"
    what: "the combined error is smaller than the sum of the PCA and primitive errors"
    source: "seed 002, Sect. IV-A par. 1 ('This error is smaller than the sum of the individual errors'): 5.9 < 3.9 + 3.9"
    config: seed002
    unit: "%"
    paper: {combined: 5.9, pca: 3.9, primitive: 3.9}
    ours:
      combined: {dataset: grasps, model: vmp, split: train, metric: combined_error_pct, method: vmp, condition: via3}
      pca: {dataset: grasps, model: vmp, split: train, metric: pca_error_pct}
      primitive: {dataset: grasps, model: vmp, split: train, metric: primitive_error_pct, method: vmp, condition: via3}
    rule: {relative: 0.2, direction: "combined < pca + primitive"}
    if_not: "the demo's errors are of other sizes (see the rows above)"
  - id: s002_fig2_20_kernels
    seed: "002"
    what: "Fig. 2: 20 kernels bring most of the gain (error at 20 below the error at 5), more add under 1 percentage point (ours: 20 against 40)"
    source: "seed 002, Sect. III-B par. 3 and Fig. 2 ('a significant impact ... is achieved by 20 weighted kernels. Increasing the number of weights beyond that does have a very small impact')"
    config: seed002
    unit: "%"
    paper: "error(20) well below error(5); error(40) close to error(20)"
    ours:
      k5: {dataset: grasps, model: vmp, split: train, metric: kernel_sweep_error_pct, method: vmp, condition: start_goal, n_kernels: 5}
      k20: {dataset: grasps, model: vmp, split: train, metric: kernel_sweep_error_pct, method: vmp, condition: start_goal, n_kernels: 20}
      k40: {dataset: grasps, model: vmp, split: train, metric: kernel_sweep_error_pct, method: vmp, condition: start_goal, n_kernels: 40}
    rule: {direction: ["k20 < k5", "k20 < k40 + 1"]}
    if_not: "the demo's grasp trajectories are smooth enough for few kernels"
  - id: s002_epsilon_all
    seed: "002"
    what: "mean ε of the grasps generated by the primitives, simulated human hand"
    source: "seed 002, Sect. IV-B par. 3 ('Over all grasps, it results in a quality of ε = 0.13'); conclusion"
    config: seed002
    unit: "1"
    paper: 0.13
    ours: {table: grasp, dataset: grasps, source: "generated:vmp", column: epsilon, agg: mean}
    rule: {relative: 0.2}
    if_not: "MuJoCo contacts on synpipe's hand model and the demo's objects, not Simox on the MMM hand and the KIT objects; the seed closes the fingers onto the surface (soft synergies), synpipe's servo may not"
  - id: s002_epsilon_power
    seed: "002"
    what: "mean ε of the generated power grasps (higher than over all grasps)"
    source: "seed 002, Sect. IV-B par. 3 ('the grasp quality increases to ε = 0.18 when considering only power grasps')"
    config: seed002
    unit: "1"
    paper: {power: 0.18, all: 0.13}
    ours:
      power: {table: grasp, dataset: grasps, source: "generated:vmp", grasp_class: power, column: epsilon, agg: mean}
      all: {table: grasp, dataset: grasps, source: "generated:vmp", column: epsilon, agg: mean}
    rule: {relative: 0.2, direction: "power > all"}
    if_not: "MuJoCo contacts on synpipe's hand model and the demo's objects, not Simox on the MMM hand"
  - id: s002_prosthesis
    seed: "002"
    what: "grasp success on the KIT prosthetic hand (237 of 252 points)"
    source: "seed 002, Sect. IV-C last par. ('a grasp success of 94.0%')"
    config: seed002
    unit: "%"
    paper: 94.0
    not_produced: "a physical prosthesis scored by an experimenter; synpipe maps the grasps onto its 2 DoF (reports/seed002, grasps_prosthesis) but executes none"
  # ------------------------------------------------------------------ seed 003 (in-hand manipulation synergies)
  - id: s003_variance_3
    seed: "003"
    what: "variance explained by three synergies on the UB Hand IV"
    source: "seed 003, Sect. 3.1 ('the three principal components of the matrix E account for >85% of the grasp postures')"
    config: seed003
    unit: "1"
    paper: "> 0.85"
    ours: {dataset: kinect_ub, model: pca_pos, split: train, metric: cumulative_explained_variance, n_synergies: 3}
    rule: {direction: "value > 0.85"}
    if_not: "CLIK retargeting of noisy fingertips spreads the variance over more joints"
  - id: s003_fig3_grasp_syn_on_manip
    seed: "003"
    what: "Fig. 3: the grasp synergies reproduce the manipulation set worse than the grasp set (red above blue, 3 synergies)"
    source: "seed 003, Sect. 3.3 par. 2 and Fig. 3 ('the error is significantly larger than in the previous case')"
    config: seed003
    unit: "rad²"
    paper: "red > blue"
    ours:
      on_manip: {dataset: kinect_ub, model: manip, split: train, metric: sq_error, method: grasp_on_manipulation, n_synergies: 3}
      on_grasps: {dataset: kinect_ub, model: manip, split: train, metric: sq_error, method: grasp_on_grasps, n_synergies: 3}
    rule: {direction: "on_manip > on_grasps"}
    if_not: "the demo's manipulations lie close to the grasp synergies' span"
  - id: s003_fig3_recomputed
    seed: "003"
    what: "Fig. 3: synergies recomputed on grasps + manipulations reduce that error (green below red, 3 synergies)"
    source: "seed 003, Sect. 3.3 par. 2 and Fig. 3 ('this solution significantly reduces the absolute square error')"
    config: seed003
    unit: "rad²"
    paper: "green < red"
    ours:
      recomputed: {dataset: kinect_ub, model: manip, split: train, metric: sq_error, method: recomputed, n_synergies: 3}
      on_manip: {dataset: kinect_ub, model: manip, split: train, metric: sq_error, method: grasp_on_manipulation, n_synergies: 3}
    rule: {direction: "recomputed < on_manip"}
    if_not: "the demo's manipulations lie close to the grasp synergies' span"
  - id: s003_fig3_extended
    seed: "003"
    what: "Fig. 3: the 3 grasp + 4 manipulation synergies give the same error as 7 recomputed ones (black on green, within 10 %)"
    source: "seed 003, Sect. 3.3 last par. and Fig. 3 ('to obtain the same result as the synergies are computed considering the whole set')"
    config: seed003
    unit: "rad²"
    paper: "black = green"
    ours:
      extended: {dataset: kinect_ub, model: manip, split: train, metric: sq_error, method: extended, n_synergies: 7}
      recomputed: {dataset: kinect_ub, model: manip, split: train, metric: sq_error, method: recomputed, n_synergies: 7}
    rule: {direction: ["extended < 1.1*recomputed", "recomputed < 1.1*extended"]}
    if_not: "the first three synergies are kept fixed, so the extension cannot match a free PCA where the manipulations are large"
  - id: s003_fig4_decrease
    seed: "003"
    what: "Fig. 4: the normalised error falls as the extended base grows (7 synergies below 3)"
    source: "seed 003, Sect. 3.3 last par. and Fig. 4 ('the error ... rapidly decreases enlarging the synergy base')"
    config: seed003
    unit: "1"
    paper: "decreasing"
    ours:
      n7: {dataset: kinect_ub, model: manip, split: train, metric: sq_error_normalised, method: extended, n_synergies: 7}
      n3: {dataset: kinect_ub, model: manip, split: train, metric: sq_error_normalised, method: extended, n_synergies: 3}
    rule: {direction: "n7 < n3"}
    if_not: "(a least-squares base that grows cannot fit worse: a miss is a bug)"
  - id: s003_table2
    seed: "003"
    what: "Table 2: the three synergy vectors e1..e3 and the zero offset of the UB Hand IV (degrees)"
    source: "seed 003, Sect. 3.1, Table 2"
    config: seed003
    unit: deg
    paper: "15 x 4 numbers"
    not_produced: "loadings of the five subjects' 36 measured grasps; the demo's Kinect grasps are synthetic and metrics.parquet holds no loadings (the model export reports/seed003/models/kinect_ub.pca_pos.json does)"
  # ------------------------------------------------------------------ seed 004 (synergies + learning)
  - id: s004_svh_variance_3
    seed: "004"
    what: "variance explained by three synergies on the Schunk 5-finger hand (9 motors)"
    source: "seed 004, Sect. 2.2 par. 2 ('the first three principal components account for >85% of the variance')"
    config: seed004
    unit: "1"
    paper: "> 0.85"
    ours: {dataset: kinect_svh, model: pca_pos, split: train, metric: cumulative_explained_variance, n_synergies: 3}
    rule: {direction: "value > 0.85"}
    if_not: "the SVH's couplings and the demo's fingertip noise"
  - id: s004_human_2pc_80
    seed: "004"
    what: "the first two PCs of human hand postures explain over 80 % (cited from Santello et al.; ours: the glove grasps)"
    source: "seed 004, Sect. 1 par. 2 ('the first two components account for >80% of the variance')"
    config: seed004
    unit: "1"
    paper: "> 0.80"
    ours: {dataset: grasps, model: pca_pos3, split: train, metric: cumulative_explained_variance, n_synergies: 2}
    rule: {direction: "value > 0.80"}
    if_not: "the demo grasps have a 3-D latent with the third (lateral) axis of comparable size"
  - id: s004_mfpca_k2
    seed: "004"
    what: "MFPCA: the number of FPCs covering 90 % of the arm motions' variance"
    source: "seed 004, Sect. 2.5 last par. ('K = 2 FPCs are enough to cover >90% of the variance')"
    config: seed004
    unit: count
    paper: 2
    ours: {dataset: mvnx_kuka, model: mfpca, split: train, metric: n_synergies_for_90pct}
    rule: {absolute: 0}
    if_not: "the demo's arm motions are household tasks from a 3-D latent, not the seed's reach-to-grasp movements"
  - id: s004_pi2_improves
    seed: "004"
    what: "PI² in the synergy space improves the network's grasps (mean cost after 4 updates below the start)"
    source: "seed 004, Sect. 3 and Fig. 7 ('Improvement of the grasp during execution of the algorithm'); Sect. 4"
    config: seed004
    unit: "1"
    paper: "improves"
    ours:
      start: {table: grasp_learning, dataset: grasps, update: 0, column: cost, agg: mean}
      after: {table: grasp_learning, dataset: grasps, update: 4, column: cost, agg: mean}
    rule: {direction: "after < start"}
    if_not: "the network's first grasps already succeed on the demo's objects, so there is little left to improve"
  - id: s004_robot
    seed: "004"
    what: "grasps on the KUKA LWR 4+ with the S5FH (Fig. 7)"
    source: "seed 004, Sect. 3 last par., Fig. 7"
    config: seed004
    unit: ""
    paper: "robot experiment"
    not_produced: "a physical robot experiment with human supervision; synpipe simulates the hand only"
