"""Results folders: runs as plain files that outlive the machine, and back into an MLflow store (`lab results
export / import`, the shipped policies). This room sits above training, evaluation, replay and reporting and
imports from them; nothing below imports it. Its files: ``export`` (write a folder and its manifest), ``verify``
(check one whole), ``read`` (its runs, ``ResultSet`` for `lab report --from`), ``importer`` (into the store, all
or nothing), ``pretrained`` (the policies shipped in lab/pretrained/).

A results folder (``results/NAME/``):
- ``runs/<run_id>/run.json``: the run's experiment, name, status, times, tags and params;
- ``runs/<run_id>/metrics.parquet``: every metric with every step (key, step, value, timestamp ms);
- a teacher: ``config/resolved.json`` and ``config/versions.json`` (config, seed, git SHA in the tags, package
  versions), ``policy.pt`` (the selected checkpoint's actor, observation normalizer included, without
  critic or optimizer: a ``weights_only`` load), ``walk.json`` (its end-of-run walk-check and selection) and
  ``logs/*.parquet``, the robot logs ``lab eval`` wrote for it (found by the run id in their metadata);
- an adaptation (lab/training/stored_adaptation.py): ``adaptation/adapted_teacher.pt``;
- a student: ``student/encoder.pt``, its export ``student/policy.onnx`` + ``student/policy.json`` and the robot
  logs ``lab eval --policy`` wrote for it (``logs/*.parquet``, the same way);
- with ``video`` (the default): ``gait.gif`` (a teacher) or ``student/gait.gif``, the policy on the paper's
  protocol for 10 s (``lab.replay.video.gait_gif``), which ``lab report --all --from`` shows;
- ``manifest.json``: every file with its sha256 and size. Exporting into an existing folder adds or replaces
  run folders and rewrites the manifest over all of them; a run folder is written beside its place and moved
  in only when complete.
A run keeps one id in every results folder and on every machine (``exported_id``): the id it was first exported
under, which `lab results import` records on the run it makes (tag ``idh.source_run_id``). An export writes the
folder, ``run.json``'s id, a student's teacher tag, its ``policy.json`` run ids and the run id in each of its
robot logs' metadata under those ids, so a run imported on a new machine and exported again (e.g. with the robot
logs made there) replaces its own folder rather than adding a second copy under a new name.
``import_results`` checks every file against the manifest (and loads every tensor file ``weights_only``)
before it writes anything, then creates each run not yet in the store (new MLflow ids; the exported id in
the tag ``idh.source_run_id``; a student's teacher tags point at the imported teacher) with its params, tags,
metric histories, status, a teacher's working folder holding resolved.json and the policy as its selected
checkpoint, and copies every run's robot logs into the data folder. ``ResultSet`` reads a folder for
``lab report --from``: no MLflow store involved.
"""
