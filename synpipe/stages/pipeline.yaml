# The pipeline, declaratively (like dvc.yaml).  One entry per stage, in run order:
#   module   - the Python module whose run(ctx) loads the inputs, calls synpipe's core
#              functions and saves the outputs; its code hash (the module and every
#              synpipe module it imports) is part of the cache key
#   foreach  - what the stage is instantiated for: each dataset, each (dataset, model)
#              pair, or nothing (one instance)
#   inputs   - name: reference.  "raw:{dataset}" is every file under the dataset's raw
#              folder; "file:<config key>" is the file that key names (none if unset);
#              "stage:{dataset}/{model}/file" is an output of that instance;
#              a "*" in place of the instance takes that output of every instance,
#              "{dataset}/*" that of every (dataset, model) instance of the dataset
#   params   - the config keys the stage reads; only these are part of its key
#              (report.title is cosmetic and declared by no stage);
#              {subtree: KEY, except: [...]} is every key of that section but those
#              listed (a model's section: a new field of a kind needs no edit here)
#   outputs  - the files the stage must produce (a trailing "/" is a folder)
#   when     - a config key: the stage has an instance only for datasets where it is set
#   vars     - extra names for the input references, each the value of a config key
#   input_files - name: "module:function": function(path) lists the other files a "file:" input
#              is made of (a xacro's includes, a URDF's collision meshes); their hashes are
#              part of the key beside the file's, and `status` names the one that changed
#   plugin   - "registry:<config key>": the registry module's code_modules(value) are code of
#              the instance too (a model's kind names its adapter, synpipe/models/): a fit's key
#              covers this module and that kind's adapter, not every kind's
# An input "a:{dataset}/f | b:{dataset}/f" takes the first alternative whose instance exists
# (a retargeted dataset's recordings come from retarget, a recorded one's from calibrate).
stages:
  - name: ingest
    module: synpipe.stages.ingest
    help: Read every raw recording of a dataset into one validated store
    foreach: [dataset]
    when: "datasets.{dataset}.raw"
    inputs:
      raw: "raw:{dataset}"
      calibration: "file:datasets.{dataset}.calibration"
      limits_model: "file:datasets.{dataset}.limits_model"
    params: ["datasets.{dataset}.format", "datasets.{dataset}.joints",
             "datasets.{dataset}.reader_options", "on_error"]
    outputs: [recordings.h5, quarantine.json, limits.json]

  - name: calibrate
    module: synpipe.stages.calibrate
    help: Raw glove counts to joint angles (two-point linear map per sensor)
    foreach: [dataset]
    when: "datasets.{dataset}.raw"
    inputs:
      recordings: "ingest:{dataset}/recordings.h5"
      quarantine: "ingest:{dataset}/quarantine.json"
    params: ["on_error"]
    outputs: [recordings.h5, quarantine.json]

  - name: retarget
    module: synpipe.stages.retarget
    help: Human fingertips / arm orientations to robot joint trajectories (batched CLIK)
    foreach: [dataset]
    when: "datasets.{dataset}.retarget"
    vars: {source: "datasets.{dataset}.retarget.source", generated: "datasets.{dataset}.retarget.generated"}
    inputs:
      # the motions a model of the source generated (retarget.generated), else its recordings
      recordings: "generate:{source}/{generated}/generated.h5 | calibrate:{source}/recordings.h5"
      quarantine: "calibrate:{source}/quarantine.json"
      subjects: "file:datasets.{dataset}.retarget.subjects"
      urdf: "file:datasets.{dataset}.retarget.urdf"
    input_files: {urdf: "synpipe.robots.urdf:urdf_files"}   # what a xacro includes
    # every retarget key but `subjects` and `urdf`: those files are inputs, hashed by content
    params: ["datasets.{dataset}.retarget.source", "datasets.{dataset}.retarget.target",
             "datasets.{dataset}.retarget.generated",
             "datasets.{dataset}.retarget.robot_options", "datasets.{dataset}.retarget.space",
             "datasets.{dataset}.retarget.scaling", "datasets.{dataset}.retarget.reference",
             "datasets.{dataset}.retarget.side", "datasets.{dataset}.retarget.tol_mm",
             "datasets.{dataset}.retarget.tol_deg", "datasets.{dataset}.retarget.max_iter",
             "datasets.{dataset}.retarget.palm_link", "datasets.{dataset}.retarget.tips",
             "datasets.{dataset}.retarget.mapping", "datasets.{dataset}.retarget.weights",
             "on_error"]
    outputs: [recordings.h5, quarantine.json, limits.json, retarget.json, frame.npz]

  - name: derive
    module: synpipe.stages.derive
    help: Fill dropped frames, joint velocities by Savitzky-Golay differentiation
    foreach: [dataset]
    inputs:
      recordings: "calibrate:{dataset}/recordings.h5 | retarget:{dataset}/recordings.h5"
      quarantine: "calibrate:{dataset}/quarantine.json | retarget:{dataset}/quarantine.json"
    params: ["derive.window", "derive.polyorder", "derive.max_gap_frames", "datasets.{dataset}.joints",
             "datasets.{dataset}.channels", "on_error"]
    outputs: [recordings.h5, quarantine.json, summary.json]

  - name: align
    module: synpipe.stages.align
    help: DTW time alignment of whole motions onto a reference per task (seed 004)
    foreach: [dataset]
    when: "datasets.{dataset}.align"
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
    params: ["datasets.{dataset}.align", "on_error"]
    outputs: [aligned.h5, align.json]

  - name: split
    module: synpipe.stages.split
    help: Train / validation / test split by recording (2:1:1, seeded, stratified)
    foreach: [dataset]
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
    params: ["split.ratios", "split.seed", "split.stratify", "split.exclude_tasks"]
    outputs: [split.json]

  - name: fit
    module: synpipe.stages.fit
    plugin: "synpipe.models:datasets.{dataset}.models.{model}.kind"
    help: Fit a synergy model on the training split
    foreach: [dataset, model]
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
      split: "split:{dataset}/split.json"
      limits: "ingest:{dataset}/limits.json | retarget:{dataset}/limits.json"
      aligned: "align:{dataset}/aligned.h5 | none"
    # the model's whole section but `generate`, `sweep` and `smoothness` (read only by the
    # generate, sweep and evaluate stages)
    params:
      - {subtree: "datasets.{dataset}.models.{model}", except: [generate, sweep, smoothness]}
    outputs: [model.npz, model.json, coefficients.h5]

  - name: sweep
    module: synpipe.stages.sweep
    plugin: "synpipe.models:datasets.{dataset}.models.{model}.kind"
    help: Validation error against the latent dimension, a model per dimension (seed 000, Fig. 2)
    foreach: [dataset, model]
    when: "datasets.{dataset}.models.{model}.sweep"
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
      split: "split:{dataset}/split.json"
    # the model's whole section but `generate` and `smoothness` (read by generate and evaluate)
    params:
      - {subtree: "datasets.{dataset}.models.{model}", except: [generate, smoothness]}
    outputs: [sweep.json]

  - name: evaluate
    module: synpipe.stages.evaluate
    plugin: "synpipe.models:datasets.{dataset}.models.{model}.kind"
    help: Reconstruction error and explained variance on the test split
    foreach: [dataset, model]
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
      split: "split:{dataset}/split.json"
      model: "fit:{dataset}/{model}/model.npz"
      aligned: "align:{dataset}/aligned.h5 | none"
    # the model's section (its `smoothness`; the rest is already in model.npz) but generate, sweep
    params:
      - {subtree: "datasets.{dataset}.models.{model}", except: [generate, sweep]}
    outputs: [metrics.parquet, example.npz]

  - name: generate
    module: synpipe.stages.generate
    plugin: "synpipe.models:datasets.{dataset}.models.{model}.kind"
    help: Motions generated in synergy space (grasp paths, manipulation, MFPCA scores)
    foreach: [dataset, model]
    when: "datasets.{dataset}.models.{model}.generate"
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
      split: "split:{dataset}/split.json"
      model: "fit:{dataset}/{model}/model.npz"
      aligned: "align:{dataset}/aligned.h5 | none"
      limits: "ingest:{dataset}/limits.json | retarget:{dataset}/limits.json"
    params: ["datasets.{dataset}.models.{model}.generate"]
    outputs: [generated.h5, generate.json, example.npz]

  - name: grasp
    module: synpipe.stages.grasp
    help: Execute the grasps in MuJoCo (seed 002's closing onto the object), their ε and a shake test
    foreach: [dataset]
    when: "datasets.{dataset}.grasp"
    vars: {generated: "datasets.{dataset}.grasp.generated"}
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
      split: "split:{dataset}/split.json"
      generated: "generate:{dataset}/{generated}/generated.h5 | none"
      objects: "file:datasets.{dataset}.grasp.objects"
      urdf: "file:datasets.{dataset}.grasp.urdf"
    input_files: {urdf: "synpipe.grasp.hands:urdf_model_files"}   # includes and collision meshes
    # the section but its files (inputs, hashed by content) and `learning` (the grasp_learning stage's)
    params:
      - {subtree: "datasets.{dataset}.grasp", except: [objects, urdf, learning]}
      - "datasets.{dataset}.retarget"   # the hand (its target) and whether the recordings were generated
      - "on_error"
    outputs: [grasp.parquet, grasp.json, pictures/]

  - name: grasp_learning
    module: synpipe.stages.grasp_learning
    help: Object features -> synergy coefficients (a network), refined by PI² on the simulated hand (seed 004)
    foreach: [dataset]
    when: "datasets.{dataset}.grasp.learning"
    vars: {learnt: "datasets.{dataset}.grasp.learning.model"}
    inputs:
      recordings: "derive:{dataset}/recordings.h5"
      model: "fit:{dataset}/{learnt}/model.npz"
      limits: "ingest:{dataset}/limits.json | retarget:{dataset}/limits.json"
      objects: "file:datasets.{dataset}.grasp.objects"
      urdf: "file:datasets.{dataset}.grasp.urdf"
    input_files: {urdf: "synpipe.grasp.hands:urdf_model_files"}   # includes and collision meshes
    params:
      - {subtree: "datasets.{dataset}.grasp", except: [objects, urdf, pictures, recordings, generated]}
      - "datasets.{dataset}.retarget"
      - "on_error"
    outputs: [grasp_learning.parquet, learning.json]

  - name: figures
    module: synpipe.stages.figures
    plugin: "synpipe.models:datasets.{dataset}.models.*.kind"
    help: Draw one dataset's own figures and tables (latent dimension, variance, error, its model kinds')
    foreach: [dataset]
    inputs:
      metrics: "evaluate:{dataset}/*/metrics.parquet"
      examples: "evaluate:{dataset}/*/example.npz"
      models: "fit:{dataset}/*/model.json"
      model_arrays: "fit:{dataset}/*/model.npz"
      sweeps: "sweep:{dataset}/*/sweep.json"
      # and the retargeting's and alignment's figures, for a dataset that has them
      retarget: "retarget:{dataset}/retarget.json | none"
      frame: "retarget:{dataset}/frame.npz | none"
      align: "align:{dataset}/align.json | none"
      aligned: "align:{dataset}/aligned.h5 | none"
      # and the generated motions' figures
      generated: "generate:{dataset}/*/generate.json"
      generated_examples: "generate:{dataset}/*/example.npz"
    # the look of the figures (report.title is cosmetic: declared by no stage)
    params: ["report.colors", "report.dpi"]
    outputs: [figures.json, figures/]

  - name: report
    module: synpipe.stages.report
    plugin: "synpipe.models:datasets.*.models.*.kind"
    help: Write metrics.parquet, figures, index.html, model exports (JSON, MAT) and data/ (HDF5) under reports/<name>/
    foreach: []
    inputs:
      metrics: "evaluate:*/metrics.parquet"
      figures: "figures:*/figures.json"
      models: "fit:*/model.json"
      model_arrays: "fit:*/model.npz"
      quarantine: "derive:*/quarantine.json"
      derived: "derive:*/summary.json"
      splits: "split:*/split.json"
      retarget: "retarget:*/retarget.json"
      align: "align:*/align.json"
      aligned: "align:*/aligned.h5"
      generated: "generate:*/generate.json"
      sweeps: "sweep:*/sweep.json"
      grasps: "grasp:*/grasp.parquet"
      grasp_summaries: "grasp:*/grasp.json"
      learning: "grasp_learning:*/grasp_learning.parquet"
      # published under data/ (synpipe.io.published)
      processed: "derive:*/recordings.h5"
      coefficients: "fit:*/coefficients.h5"
      generated_motions: "generate:*/generated.h5"
    # quality: the thresholds of the verdicts (judging is cheap: only the report re-runs)
    params: ["name", "quality"]
    # and each of metrics, quality, retarget, align, generate, sweep, grasp, grasp_learning and
    # coupling .parquet where it has rows (no empty tables; index.html lists those written)
    outputs: [index.html, figures/, models/, data/]
