# The pipeline `make demo` runs on the embedded demo corpus (synpipe demo --size small).
# Paths are relative to the workspace (the project folder).  This file ships in the package
# (synpipe/demo/demo.yaml; configs/demo.yaml is a link to it); `synpipe demo --out DIR` writes a
# copy to DIR/synpipe.yaml with its paths pointing into DIR.  Precedence:
# command-line options > this file > the defaults in synpipe/config.py.
name: demo
jobs: 2
on_error: fail

datasets:
  bimanual:                       # KIT bimanual-style arm motions, MMM XML, 100 Hz
    raw: data/raw/demo/bimanual
    joints: [LSx_joint, LSy_joint, LSz_joint, LEx_joint, LEz_joint, LWx_joint, LWy_joint,
             RSx_joint, RSy_joint, RSz_joint, REx_joint, REz_joint, RWx_joint, RWy_joint]
    models:
      # seed 000: PCA against AE / VAE; `sweep` refits at latent dimensions 1..14 (Fig. 2), the
      # VAEs' `generate` makes motions between key configurations (V-C, Table II)
      pca_pos:    {kind: pca, features: posture, n_synergies: 5, sweep: {}}
      pca_posvel: {kind: pca, features: posture_velocity, n_synergies: 10, standardize: true, sweep: {}}
      ae_pos:     {kind: ae, features: posture, n_synergies: 5, sweep: {epochs: 20}}
      ae_posvel:  {kind: ae, features: posture_velocity, n_synergies: 10, sweep: {epochs: 20}}
      vae_pos:    {kind: vae, features: posture, n_synergies: 5, generate: {tasks: [pour, wipe], geodesic_points: 30}}
      vae_posvel: {kind: vae, features: posture_velocity, n_synergies: 10, generate: {tasks: [pour, wipe], geodesic_points: 20}}
  grasps:                         # CyberGlove grasps, raw counts + two-point calibrations
    raw: data/raw/demo/grasps
    # issue 16: the recorded grasps and the synergy primitives' on the simulated human hand (MuJoCo;
    # seed 002, IV-B), and seed 004's network + PI² on 3 synergies, for held-out objects
    grasp: {objects: data/raw/demo/objects.yaml, generated: vmp,
            learning: {model: pca_pos3, updates: 4, samples: 6}}   # (demo-sized; default 5 x 8)
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 6}              # seed 002
      pca_posvel: {kind: pca, features: posture_velocity, n_synergies: 12, standardize: true}
      # seed 001: PCA, VAE and GP-LVM of the same latent dimension (smoothness, regrasps), and the
      # CVAE on grasp type and size (the thumb-index fingertip distance of the hand model)
      pca_pos3:   {kind: pca, features: posture, n_synergies: 3}
      vae_pos:    {kind: vae, features: posture, n_synergies: 3}
      gplvm_pos:  {kind: gplvm, features: posture, n_synergies: 3, epochs: 60}
      cvae_pos:   {kind: cvae, features: posture, n_synergies: 3, generate: {}}   # postures by type, size
      # seed 002: a via-point movement primitive per grasp type on the trajectories of 6 PCA
      # synergies (20 kernels); `generate` adapts them (start, goal, via-points, tau)
      vmp:        {kind: vmp, n_synergies: 6, n_kernels: 20, generate: {}}

  kinect:                         # Kinect fingertips + back-of-hand panel (seed 003): the
    raw: data/raw/demo/kinect     # fingertips in the palm frame fitted to the panel, in m
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: auto}
      pca_posvel: {kind: pca, features: posture_velocity, n_synergies: auto, standardize: true}
  mvnx:                           # Xsens MVN arm motions (seed 004), joint angles deg -> rad
    raw: data/raw/demo/mvnx
    joints: [jRightShoulder.x, jRightShoulder.y, jRightShoulder.z, jRightElbow.y, jRightElbow.z,
             jRightWrist.x, jRightWrist.z, jLeftShoulder.x, jLeftShoulder.y, jLeftShoulder.z,
             jLeftElbow.y, jLeftElbow.z, jLeftWrist.x, jLeftWrist.z]
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 5}
      pca_posvel: {kind: pca, features: posture_velocity, n_synergies: 10, standardize: true}
  glove_bag:                      # ROS 1 bags of raw glove counts (CyberGlove driver topic)
    raw: data/raw/demo/glove_bag
    reader_options: {topic: /cyberglove/raw/joint_states}
    calibration: data/raw/demo/glove_bag/g01_right.cal   # the bags name no calibration
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 6}
  glove_ros2:                     # ROS 2 (MCAP) bags of calibrated glove angles
    raw: data/raw/demo/glove_ros2
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 6}


  # Retargeted datasets (issue 4): robot joint trajectories made from another dataset by CLIK;
  # they have no raw folder and go through derive / split / fit / evaluate like the others.
  kinect_ub:                      # the Kinect grasps on the UB Hand IV (seed 003): 15 joints; its
    retarget: {source: kinect, target: ub_hand_iv, subjects: data/raw/demo/subjects.yaml,
               mapping: displacement}   # table prints no palm-to-finger transforms (assumed)
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3, generate: {}}  # seed 003
      manip:      {kind: manipulation, n_synergies: 3, n_manipulation: 4, generate: {}}  # seed 003, 3.3
  kinect_svh:                     # ... on the Schunk SVH from its URDF (seed 004): 9 motors, mimic
    retarget: {source: kinect, target: schunk_svh, subjects: data/raw/demo/subjects.yaml}
    models:                       # (needs ../shared/data/real/reference/robot_hands)
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  kinect_shadow:                  # ... on the Shadow hand from its URDF: 22 joints below the palm
    retarget: {source: kinect, target: shadow_hand, subjects: data/raw/demo/subjects.yaml}
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  kinect_allegro:                 # ... on the four-fingered Allegro hand from its URDF: 16 joints
    retarget: {source: kinect, target: allegro_hand, subjects: data/raw/demo/subjects.yaml}
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  grasps_prosthesis:              # the glove grasps on the 2-DoF KIT prosthesis (seed 002, IV-C)
    retarget: {source: grasps, target: kit_prosthesis}
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 1}
  grasps_svh:                     # ... and on the 9 SVH motors, one glove sensor per joint
    retarget: {source: grasps, target: schunk_svh}
    grasp: {objects: data/raw/demo/objects.yaml}   # the SVH from its URDF, collision meshes and all
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  vmp_prosthesis:                 # the grasps the synergy primitives generate, on the prosthesis
    retarget: {source: grasps, generated: vmp, target: kit_prosthesis}   # (seed 002, IV-C)
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 1}
  vmp_svh:                        # ... and on the SVH (needs ../shared, like grasps_svh)
    retarget: {source: grasps, generated: vmp, target: schunk_svh}
    grasp: {objects: data/raw/demo/objects.yaml}
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
  mvnx_kuka:                      # the right arm of the MVNX motions on the KUKA LWR 4+ (seed 004)
    retarget: {source: mvnx, target: kuka_lwr4p, side: right}
    align: {by: task, reference: medoid, band: 0.1, length: 100}   # DTW, seed 004 2.4
    models:
      pca_pos:    {kind: pca, features: posture, n_synergies: 3}
      mfpca:      {kind: mfpca, n_synergies: auto, variance_threshold: 0.9, generate: {}}  # seed 004

derive:                           # seed 000, III-A
  window: 21
  polyorder: 3
  max_gap_frames: 10

split:
  ratios: [2, 1, 1]               # train : validation : test, by recording
  seed: 0
  stratify: true                  # per task / grasp type

report:                           # cosmetic: changing these invalidates nothing
  title: synpipe demo report
  dpi: 110
