# Seed 004 (Human Cognition-Inspired Robotic Grasping, Ficuciello et al.) on the demo's `full`
# corpus (`synpipe demo --size full --out data/raw/demo_full`).  The Schunk hand's URDF is read
# from ../shared/data/real/reference/robot_hands (GPL, never copied here).  No page numbers in the
# seed text: sources are sections, equations and figures.
name: seed004
jobs: 2
on_error: fail

datasets:
  kinect:                         # Sect. 2.1: fingertips in the palm frame of the reference panel
    raw: data/raw/demo_full/kinect
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  kinect_svh:                     # Sect. 2.1.1: the S5FH, 9 motors, couplings of eq. 1
    retarget: {source: kinect, target: schunk_svh, subjects: data/raw/demo_full/subjects.yaml}
    models:
      # Sect. 2.2: "the first three principal components account for >85% of the variance" (9x9)
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  grasps:                         # Sect. 3: the network + PI² in the space of 3 hand synergies
    raw: data/raw/demo_full/grasps
    grasp: {objects: data/raw/demo_full/objects.yaml,
            learning: {model: pca_pos3}}   # PI² updates and samples: synpipe's defaults (5 x 8)
    models:
      pca_pos3:   {kind: pca, features: posture, n_synergies: 3}   # Sect. 4: "3 hand synergies"
  mvnx:                           # Sect. 2.4: Xsens MVN arm motions
    raw: data/raw/demo_full/mvnx
    joints: [jRightShoulder.x, jRightShoulder.y, jRightShoulder.z, jRightElbow.y, jRightElbow.z,
             jRightWrist.x, jRightWrist.z]
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  mvnx_kuka:                      # Sect. 2.4: the right arm on the KUKA LWR 4+ by two CLIKs
    retarget: {source: mvnx, target: kuka_lwr4p, side: right}
    align: {by: task, reference: medoid, band: 0.1, length: 100}   # Sect. 2.4: DTW
    models:
      # Sect. 2.5: MFPCA; "K = 2 FPCs are enough to cover >90% of the variance" (auto: the fewest
      # reaching variance_threshold 0.9); Sect. 4: "2 arm synergies"
      mfpca:      {kind: mfpca, n_synergies: auto, variance_threshold: 0.9, generate: {}}

split:                            # not in the seed: synpipe's 2:1:1 by recording
  ratios: [2, 1, 1]
  seed: 0
  stratify: true

report:
  title: "reproduction of seed 004 (synergies + learning for grasping)"
