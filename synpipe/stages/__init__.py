"""Stage implementations: each ``run(ctx)`` loads inputs, calls the core, saves outputs.

The declarative definitions (inputs, params, outputs) are in ``stages/pipeline.yaml``.
"""
