# Seed 003 (Experimental Evaluation of Synergy-Based In-Hand Manipulation, Palli, Ficuciello et al.)
# on the demo's `full` corpus (`synpipe demo --size full --out data/raw/demo_full`: Kinect fingertip
# grasps and in-hand manipulations), retargeted onto the UB Hand IV (Table 1).  No page numbers in
# the seed text: sources are sections, tables, figures and equations.
name: seed003
jobs: 2
on_error: fail

datasets:
  kinect:                         # Sect. 2: Kinect fingertips and the back-of-hand panel, in m
    raw: data/raw/demo_full/kinect
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  kinect_ub:                      # Sect. 3.1: "scaling the hand dimensions of the 5 subjects", CLIK
    retarget: {source: kinect, target: ub_hand_iv, subjects: data/raw/demo_full/subjects.yaml,
               mapping: displacement}   # Table 1 prints no palm-to-finger transforms (assumed)
    models:
      # Sect. 3.1: "the three principal components of E account for >85%" (15 joints, eq. 1-3)
      pca_pos:    {kind: pca, features: posture, n_synergies: 3, generate: {}}
      # Sect. 3.3, eqs. 5-10: three grasp synergies extended by "four additional manipulation
      # synergies" (four object DoF); Figs. 3-4 are its sq_error curves
      manip:      {kind: manipulation, n_synergies: 3, n_manipulation: 4, generate: {}}

split:                            # not in the seed (it fits on all 36 grasps): synpipe's 2:1:1
  ratios: [2, 1, 1]
  seed: 0
  stratify: true

report:
  title: "reproduction of seed 003 (in-hand manipulation synergies)"
