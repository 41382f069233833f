"""`lab sweep`: Optuna studies over the ID head's coefficients and seeds, local or distributed, crash-safe.

A study is a TOML file in ``studies/`` (see ``studies/dyn_coeffs.toml``). The parent process creates
the study once and enqueues exactly the trials still missing (N for a search, one per point for a
grid), then runs K worker processes; each takes queued trials until none is left. A trial trains
every seed of the study as one MLflow child run under a parent run for the trial (tags idh.study,
idh.trial, idh.params_hash), reports the running mean score after each seed (pruning), and returns the
mean score. Fault tolerance: Optuna heartbeats; a trial whose worker died is failed after the grace
period and re-queued with the same params (Optuna's RetryHeartbeatStaleTrialCallback); its finished seeds are found in
MLflow by (study, params hash, seed) and not trained again. A diverged training fails its trial and
the study goes on. Re-running the same command resumes the study.

Storage (``lab.sweep.storage``): default the journal file ``<data>/optuna/journal.log`` (one machine;
a dead worker is told by its free lease lock and its trial re-queued at once), or ``--storage
postgresql://...`` for several machines, each running the same command against it (heartbeats).
Workers end with their parent, however it dies.

Modules: ``spec`` (a study file and its checks), ``study`` (the Optuna study, sampler, pruner, queue),
``objective`` (a trial's point, the pre-flight points, the score), ``trial`` (one trial's seeds), ``driver``
(the parent, its workers, recovery, the status table), ``storage`` (journal or PostgreSQL, worker leases).
"""
