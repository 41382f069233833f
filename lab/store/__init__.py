"""Where runs live: the MLflow store (tracking), run records and tags, data paths, run listings, results
folders (export/import) and the shipped pretrained policies."""
