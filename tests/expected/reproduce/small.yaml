# The --set overrides that switch each seed config (configs/seed00N.yaml) from the demo's `full`
# corpus to its `small` one (`synpipe demo --size small --out data/raw/demo`) with fewer epochs,
# so that `make reproduce-check` runs in minutes.  `synpipe reproduce --sets-file THIS` applies them.
seed000:
  - 'datasets.bimanual.raw=data/raw/demo/bimanual'
  - 'datasets.bimanual.models.ae_pos.epochs=20'
  - 'datasets.bimanual.models.ae_pos.sweep={epochs: 20, dims: [1, 3, 5, 7, 10, 14]}'
  - 'datasets.bimanual.models.ae_posvel.epochs=20'
  - 'datasets.bimanual.models.ae_posvel.sweep={epochs: 20, dims: [1, 3, 5, 7, 10, 14]}'
  - 'datasets.bimanual.models.vae_pos.epochs=40'
  - 'datasets.bimanual.models.vae_pos.generate={tasks: [pour, wipe], geodesic_points: 20}'
  - 'datasets.bimanual.models.vae_posvel.epochs=40'
  - 'datasets.bimanual.models.vae_posvel.generate={tasks: [pour, wipe], geodesic_points: 20}'
seed001:
  - 'datasets.grasps.raw=data/raw/demo/grasps'
  - 'datasets.grasps.models.ae_pos2.epochs=40'
  - 'datasets.grasps.models.vae_pos2.epochs=40'
  - 'datasets.grasps.models.gplvm_pos2.epochs=40'
  - 'datasets.grasps.models.cvae_pos2.epochs=40'
seed002:
  - 'datasets.grasps.raw=data/raw/demo/grasps'
  - 'datasets.grasps.grasp.objects=data/raw/demo/objects.yaml'
seed003:
  - 'datasets.kinect.raw=data/raw/demo/kinect'
  - 'datasets.kinect_ub.retarget.subjects=data/raw/demo/subjects.yaml'
seed004:
  - 'datasets.kinect.raw=data/raw/demo/kinect'
  - 'datasets.kinect_svh.retarget.subjects=data/raw/demo/subjects.yaml'
  - 'datasets.grasps.raw=data/raw/demo/grasps'
  - 'datasets.grasps.grasp.objects=data/raw/demo/objects.yaml'
  - 'datasets.grasps.grasp.learning={model: pca_pos3, updates: 4, samples: 6}'
  - 'datasets.mvnx.raw=data/raw/demo/mvnx'
