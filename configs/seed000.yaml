# Seed 000 (Kinematic Synergies in Human Bimanual Manipulation) at the paper's settings, on the
# demo's `full` corpus (`synpipe demo --size full --out data/raw/demo_full`: 588 bimanual motions,
# the size of the KIT Bimanual Manipulation Dataset, Sect. III-A).  `make reproduce` runs it;
# docs/reproduction.md has its durations and what reproduces.  The seed text has no page numbers:
# sources are named by section, table and figure.
name: seed000
jobs: 2
on_error: fail

datasets:
  bimanual:
    raw: data/raw/demo_full/bimanual
    # Sect. III-A: "both arms with a three DoF shoulder joint and two DoF elbow and wrist joints ...
    # 14 joint angles"
    joints: [LSx_joint, LSy_joint, LSz_joint, LEx_joint, LEz_joint, LWx_joint, LWy_joint,
             RSx_joint, RSy_joint, RSz_joint, REx_joint, REz_joint, RWx_joint, RWy_joint]
    models:
      # Sect. V-A: "a PCA ... with the five (for posture only) or ten (for posture and velocity)
      # most informative principal components"; Fig. 2: PCA pos / pos+vel over the dimensions.
      # (standardize: posture and velocity are in different units; the seed does not say)
      pca_pos:    {kind: pca, features: posture, n_synergies: 5, sweep: {}}
      pca_posvel: {kind: pca, features: posture_velocity, n_synergies: 10, standardize: true, sweep: {}}
      # Fig. 2: "AE pos" and "AE pos+vel" over latent dimensions 1..14 (sweep {}: dims 1..14), each
      # trained as Table I says, 300 epochs; Sect. IV-A: five (posture) and ten (posture and
      # velocity) latent dimensions; three tanh layers in the encoder and the decoder (the widths
      # are the seed's "hyperparameter search", not printed: synpipe's default [128, 64])
      ae_pos:     {kind: ae, features: posture, n_synergies: 5, epochs: 300, sweep: {epochs: 300}}
      ae_posvel:  {kind: ae, features: posture_velocity, n_synergies: 10, epochs: 300, sweep: {epochs: 300}}
      # Sect. IV-B / Table I: the VAE, 300 training epochs (RBF iterations 100, L1 1e-7 and gradient
      # clipping 1 are synpipe's fixed training settings, synpipe/core/vae.py); Sect. V-C / Table II:
      # motions between key configurations of a pouring and an opening demonstration
      vae_pos:    {kind: vae, features: posture, n_synergies: 5, epochs: 300,
                   generate: {tasks: [pour, open_bottle]}}
      vae_posvel: {kind: vae, features: posture_velocity, n_synergies: 10, epochs: 300,
                   generate: {tasks: [pour, open_bottle]}}

derive:                           # Sect. III-A: "a third-order Savitzky-Golay-Filter with a window size of 21"
  window: 21
  polyorder: 3
  max_gap_frames: 10

split:                            # Sect. IV: "split into training, validation and test set by a ratio of 2:1:1"
  ratios: [2, 1, 1]
  seed: 0
  stratify: true

report:
  title: "reproduction of seed 000 (bimanual synergies, VAE + Riemannian metric)"
